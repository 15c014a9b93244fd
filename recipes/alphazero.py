"""Chapter 14: AlphaZero — self-play with MCTS on Ray actors, a replay of positions, one learner, an evaluator.

    python -m recipes.alphazero --env gomoku --board-size 3 --win-length 3     # tic-tac-toe from scratch, minutes
    python -m recipes.alphazero --env gomoku --board-size 9                    # Gomoku 9×9, CPU preset
    python -m recipes.alphazero --env go                                       # Go 9×9, CPU preset
    python -m recipes.alphazero --env go --preset book --ray-address auto      # the book's settings, on a cluster
    python -m recipes.alphazero --env gomoku --init-from book:training_steps_219000.ckpt   # start from the book's net

Algorithm (book 14.3), repeated until --total-frames positions have been played:
    self-play: each of the N actors plays games_per_actor games at once with the newest network f_θ; per move, MCTS
        (PUCT, Dirichlet root noise, tree reuse, 8 leaves per round) gives π(·|s) = N(s, ·) / Σ N(s, ·), and the
        move is drawn from π^(1/τ), τ 1 for the first 16 moves, then τ → 0; Go resigns below the threshold.
        --search gumbel instead (the CPU presets' search, but tic-tac-toe's): Gumbel-Top-k root actions,
        Sequential Halving, π = softmax(logits + σ(completed Q)), the move Sequential Halving chose
        (modules/gumbel.py). --full-search-prob p < 1 (playout caps): a fraction p of the moves get the full
        search and are policy targets, the rest --fast-simulations
    replay: every position (s, π, z), z the game's outcome for the player to move at s, into a uniform buffer
        (with playout caps also its policy weight: 0 for a fast search's move, whose π does not train)
    ---- the update ------------------------------------------------------------------------------------------
        (p, v) = f_θ(s) on a sampled batch, each position under one of the board's 8 symmetries
        l = −πᵀ log p + (z − v)²;  SGD with momentum 0.9 and weight decay c‖θ‖² (modules/az_loss.py)
    evaluation, every --eval-every positions: f_θ with search against the previous evaluated network (Elo, the
        book's only yardstick) and against references that do not drift: a random player, plain MCTS with random
        rollouts (Gomoku; also --ladder, rungs of 250-4,000 playouts whose Elo is fixed per board, on which the
        network's anchored Elo is fitted), perfect play (boards small enough to solve: tic-tac-toe)

No gating, as the book: actors always play the latest θ. Actors play the next round while the learner trains on
the one that came back, so θ in self-play is one round old. frames are self-play positions (moves played).
"""

from __future__ import annotations

import copy
import dataclasses
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, ClassVar, Literal

import numpy as np
import torch
import tyro
from tensordict.nn import TensorDictModule

from envs.board import Go, Gomoku
from envs.errors import ConfigError
from modules import players
from modules.az_data import augment, position_buffer
from modules.az_loss import AlphaZeroLoss
from modules.az_network import AlphaZeroNet, network_evaluator, read_network
from modules.mcts_ladder import CALIBRATION_GAMES, RUNGS, Ladder, board_name, rung_player
from modules.minimax import Minimax
from modules.players import elo_update, mcts_player, play_match, random_player
from modules.self_play import Resignation
from recipes.common.config import check_int, check_positive, check_unit, main, saved_options
from recipes.common.device import resolve_device
from recipes.common.learning import Attributes, LearningConfig, Trainer, gradient_step
from recipes.common.ray_cluster import ray_session
from recipes.common.ray_self_play import SelfPlaySource
from recipes.common.seeding import seed_everything

# The book's training_go.py / training_gomoku.py (pipeline.py): nets, simulations, batch, replay, games before
# training, 1000 learner steps per 5000 new games (≈ 2.5 samples per position on Go, ≈ 1.7 on Gomoku).
BOOK = {
    "go": dict(num_blocks=10, filters=128, fc=128, num_simulations=200, batch_size=1024, replay_capacity=12_500_000,
               min_games=20_000, sample_reuse=2.5, lr=0.01, lr_milestones=(100_000, 150_000), games_per_actor=8,
               resign_threshold=-0.88, total_frames=100_000_000, eval_every=400_000, checkpoint_every=400_000),
    "gomoku": dict(num_blocks=10, filters=40, fc=80, padding=3, num_simulations=380, batch_size=256,
                   replay_capacity=2_250_000, min_games=5_000, sample_reuse=1.7, lr=0.01,
                   lr_milestones=(100_000, 150_000), games_per_actor=8, total_frames=40_000_000,
                   eval_every=150_000, checkpoint_every=150_000),
}
# Sizes that learn on a 2-core CPU: small nets, fewer simulations, many games per actor (one network call for all),
# and Gumbel search, which learned far more per wall-clock minute than the book's PUCT on Gomoku 6×6 (tic-tac-toe
# keeps PUCT, whose networks never lost to perfect play; its Gumbel needs more self-play noise than the paper's to
# see the lines perfect play takes)
CPU = {
    "go": dict(num_blocks=4, filters=32, fc=64, num_simulations=48, batch_size=256, replay_capacity=200_000,
               min_games=64, sample_reuse=4.0, lr=0.02, games_per_actor=16, resign_threshold=-0.9, settle=True,
               total_frames=200_000, eval_every=20_000, checkpoint_every=20_000, eval_games=8, search="gumbel"),
    "gomoku": dict(num_blocks=4, filters=32, fc=64, num_simulations=64, batch_size=256, replay_capacity=200_000,
                   min_games=128, sample_reuse=4.0, lr=0.02, games_per_actor=32, total_frames=200_000,
                   eval_every=20_000, checkpoint_every=20_000, eval_games=20, search="gumbel"),
    # Gomoku on 4×4 to 7×7 (e.g. 6×6, k 4): small enough for a CPU; Gumbel search, judged on the MCTS ladder
    "small-gomoku": dict(num_blocks=2, filters=32, fc=32, num_simulations=32, batch_size=128, replay_capacity=50_000,
                         min_games=64, sample_reuse=8.0, lr=0.02, games_per_actor=32, opening_moves=8,
                         dirichlet_alpha=0.3, total_frames=30_000, eval_every=10_000, checkpoint_every=10_000,
                         eval_games=50, eval_simulations=128, search="gumbel"),
    "tic-tac-toe": dict(num_blocks=2, filters=32, fc=32, num_simulations=32, batch_size=128, replay_capacity=20_000,
                        min_games=128, sample_reuse=8.0, lr=0.02, games_per_actor=64, opening_moves=9,
                        dirichlet_alpha=0.5, total_frames=25_000, eval_every=5_000, checkpoint_every=5_000,
                        eval_games=20, eval_simulations=64, gumbel_scale=3.0),
}


@dataclass
class Config(LearningConfig):
    env: Literal["go", "gomoku"] = "gomoku"
    """game: go (komi, positional superko by default) or gomoku (k in a row, overlines win); gomoku 3×3, k 3 is
    tic-tac-toe, which has a preset of its own and is checked against perfect play, as boards up to 7×7 have one"""
    preset: Literal["cpu", "book"] = "cpu"
    """cpu: sizes that learn on a 2-core machine; book: the book's settings for the game (options given win)"""
    board_size: int = 0
    """N, the board is N×N (0: the game's usual size, 9 for Go, 13 for Gomoku)"""
    win_length: int = 5
    """gomoku: stones in a row that win"""
    komi: float = 7.5
    """go: points added to white's area score"""
    ko: Literal["positional", "simple"] = "positional"
    """go: positional superko, or simple ko (the book's rule)"""
    # --- self-play --------------------------------------------------------------------------------------------
    num_actors: int = 2
    """Ray actors playing self-play games (the book: 113-118 processes on its GPUs)"""
    games_per_actor: int = 32
    """games each actor plays at once; the leaves of all of them go to the network in one call"""
    num_simulations: int = 64
    """MCTS simulations per move (the book: 200 Go, 380 Gomoku)"""
    leaves_per_round: int = 8
    """descents per round kept apart by virtual loss, evaluated together (the book: 8)"""
    search: Literal["puct", "gumbel"] = "puct"
    """puct: the book's search (PUCT, Dirichlet root noise, π = visit counts, τ schedule, tree reuse); gumbel:
    Gumbel AlphaZero's (Danihelka et al. 2022; modules/gumbel.py): Gumbel-Top-k root actions, Sequential Halving of
    the simulations, π = softmax(logits + σ(completed Q)), deterministic interior selection, a fresh tree per move;
    in self-play, evaluation and GTP games. The CPU presets take gumbel, which learned far more per wall-clock minute
    than puct on Gomoku 6×6, except tic-tac-toe's, where puct's networks never lost to perfect play at the preset's
    25k positions (gumbel's at 8 simulations did not either, given --random-opening-moves 1 --total-frames 50000
    --lr-milestones 2500); the book presets keep the book's puct"""
    max_considered_actions: int = 16
    """gumbel: root actions sampled for Sequential Halving (the paper's and mctx's 16)"""
    gumbel_scale: float = 1.0
    """gumbel: scale of the root's Gumbel noise in self-play (1: the paper's and mctx's; larger acts like a
    temperature above 1 on the improved policy: more varied games); evaluation games after --eval-opening-moves and
    GTP games play the search's best"""
    full_search_prob: float = 1.0
    """playout cap randomisation (KataGo): probability that a self-play move gets the full search (--num-simulations,
    root noise) and becomes a policy target; the other moves get --fast-simulations and train only the value
    (1: every move is a full search, as the book)"""
    fast_simulations: int = 0
    """simulations of a fast-search move when --full-search-prob < 1 (0: a quarter of --num-simulations)"""
    search_value_weight: float = 0.0
    """λ of the value target (1 − λ) · z + λ · v: z the game's outcome, v the root search's value of the position
    (gumbel: Σ π' · completed Q; puct: the root's mean W / N); z is what the noisy self-play that followed did, v what
    the search expected (0: z alone, the book's; modules/self_play.py)"""
    random_opening_moves: int = 0
    """self-play: the first k moves of every game are uniformly random legal moves (their positions still train: π
    from the search, z from the game), so the openings a sharp policy never plays are learned too (0: none, the
    book's)"""
    dirichlet_epsilon: float = 0.25
    """ε of the Dirichlet noise mixed into the root prior in self-play (0: none)"""
    dirichlet_alpha: float = 0.03
    """α of that noise (the book: 0.03)"""
    opening_moves: int = 16
    """moves played from π with τ 1; after them the most visited move (the book: 16)"""
    resign_threshold: float = -1.0
    """go: resign when the root value is below this after --resign-after moves (the book: -0.88; -1: never)"""
    resign_after: int = 40
    """go: moves before resignation is allowed (the book: 40)"""
    pass_after: int = 0
    """go: the search considers a pass only from this move on, unless nothing else is legal, in self-play and in
    evaluation (0: any time, as the book; -1: half the board's points; a small net otherwise learns that white
    wins by passing; --settle, the CPU preset's, is the stronger cure)"""
    settle: bool = False
    """go: the search plays games out to a settled board: it never fills its own eyes and passes only when nothing
    else is left or when the pass wins right after the opponent's, in self-play and in evaluation, so the area
    count that scores the game is its true result (the CPU preset's; the book: off, the search passes freely)"""
    resign_playout_fraction: float = 0.1
    """go: fraction of games that never resign, whose winners calibrate the threshold to 5% false positives"""
    # --- network and learner ----------------------------------------------------------------------------------
    num_blocks: int = 4
    """residual blocks of the network (the book: 10)"""
    filters: int = 32
    """convolution filters (the book: 128 Go, 40 Gomoku)"""
    fc: int = 64
    """units of the value head's hidden layer (the book: 128 Go, 80 Gomoku)"""
    padding: int = 1
    """padding of the first convolution (the book: 1 Go, 3 Gomoku)"""
    batch_size: int = 256
    """positions per learner step (the book: 1024 Go, 256 Gomoku)"""
    lr: float = 0.02
    """SGD learning rate (the book: 0.01)"""
    lr_milestones: tuple[int, ...] = ()
    """learner steps at which lr is multiplied by 0.1 (the book: 100k and 150k)"""
    momentum: float = 0.9
    """SGD momentum"""
    weight_decay: float = 1e-4
    """c, the L2 penalty on θ (SGD weight decay)"""
    replay_capacity: int = 200_000
    """positions kept in the replay (the book: 12.5M Go, 2.25M Gomoku)"""
    min_games: int = 128
    """self-play games before the first learner step (the book: 20k Go, 5k Gomoku)"""
    sample_reuse: float = 4.0
    """learner samples per new self-play position (steps per round = new positions × this / batch size)"""
    init_from: str = ""
    """start from a network: book:<file> (the book's published .ckpt), a run directory or a .pt file"""
    # --- evaluation ----------------------------------------------------------------------------------------------
    eval_games: int = 20
    """games against each opponent per evaluation, colours alternating (the book: 1 against the previous net)"""
    eval_simulations: int = 0
    """MCTS simulations per move in evaluation games (0: --num-simulations; the small-Gomoku preset: 128)"""
    eval_opening_moves: int = 2
    """first moves of evaluation games drawn from π with τ 1, so the games differ"""
    ladder: tuple[int, ...] = RUNGS
    """gomoku larger than 3×3: also play pure MCTS with random rollouts at these playouts per move in each
    evaluation, rungs whose Elo is fixed per board (MCTS-1000 rated 0; modules/mcts_ladder.py), and rate the network
    on them, anchored_elo (a Bradley-Terry fit over every evaluation game, the rungs fixed); 0 for none"""
    ladder_games: int = 0
    """games against each rung per evaluation, colours alternating (0: --eval-games)"""
    ladder_calibration_games: int = CALIBRATION_GAMES
    """games per pair of rungs when the board has no shipped calibration and the first evaluation measures one"""
    gnugo_level: tuple[int, ...] = (1,)
    """go: also play GNU Go at these levels (0-10) in each evaluation, through GTP, e.g. --gnugo-level 1 5 10
    (-1: not)"""
    gnugo_games: int = 4
    """go: games against GNU Go at each level per evaluation, colours alternating"""
    ray_address: str = ""
    """empty: start a local Ray instance on this machine's cores; auto or host:port: join a running cluster"""

    PRESETS: ClassVar = {"cpu": CPU, "book": BOOK}
    # options of every learning recipe that self-play has no use for: kept off the command line
    num_envs: Annotated[int, tyro.conf.Suppress] = 8
    eval_episodes: Annotated[int, tyro.conf.Suppress] = 10
    save_video: Annotated[bool, tyro.conf.Suppress] = False
    eval_every: int = 20_000
    checkpoint_every: int = 20_000
    total_frames: int = 200_000

    def __post_init__(self) -> None:
        if self.board_size == 0:
            self.board_size = 9 if self.env == "go" else 13
        if isinstance(self.gnugo_level, int):  # one level (and config.json of runs from before levels were a list)
            self.gnugo_level = (self.gnugo_level,)
        if isinstance(self.ladder, int):  # one rung, or 0 for none, given from code
            self.ladder = (self.ladder,)
        super().__post_init__()
        if self.pass_after == -1:  # resolved here, so that config.json records the move
            self.pass_after = self.board_size ** 2 // 2
        if self.fast_simulations == 0 and self.full_search_prob < 1:  # resolved here too
            self.fast_simulations = max(1, self.num_simulations // 4)

    def evaluation_simulations(self) -> int:
        """Simulations per move in evaluation games: --eval-simulations, or the training search's where it is 0."""
        return self.eval_simulations or self.num_simulations

    def env_family(self) -> str:
        if self.env == "gomoku" and self.board_size <= 7:
            return "tic-tac-toe" if self.board_size <= 3 else "small-gomoku"
        return self.env

    def validate(self) -> None:
        super().validate()
        if self.env == "gomoku" and not 1 <= self.win_length <= self.board_size:
            raise ConfigError("win_length", self.win_length, f"must be in 1..{self.board_size} (--board-size)")
        for name in ("num_actors", "games_per_actor", "num_simulations", "leaves_per_round", "num_blocks", "filters",
                     "fc", "batch_size", "replay_capacity", "eval_games", "board_size", "max_considered_actions"):
            check_int(self, name)
        for name in ("opening_moves", "resign_after", "min_games", "eval_simulations", "eval_opening_moves",
                     "padding", "gnugo_games", "pass_after"):
            check_int(self, name, lo=0)
        check_positive(self, "lr")
        check_positive(self, "sample_reuse")
        if not 0 <= self.gumbel_scale < float("inf"):
            raise ConfigError("gumbel_scale", self.gumbel_scale, "must be a finite number >= 0")
        check_unit(self, "dirichlet_epsilon")
        check_unit(self, "full_search_prob", open_low=True)
        check_unit(self, "search_value_weight")
        check_int(self, "fast_simulations", lo=0)
        check_int(self, "random_opening_moves", lo=0)
        if self.full_search_prob < 1 and not 1 <= self.fast_simulations <= self.num_simulations:
            raise ConfigError("fast_simulations", self.fast_simulations, f"must be in 1..{self.num_simulations} "
                              "(--num-simulations) with --full-search-prob below 1")
        check_unit(self, "resign_playout_fraction")
        check_unit(self, "momentum")
        if not self.dirichlet_alpha > 0:
            raise ConfigError("dirichlet_alpha", self.dirichlet_alpha, "must be > 0")
        for level in self.gnugo_level:
            if not -1 <= level <= 10:
                raise ConfigError("gnugo_level", level, "must be in 0..10 (GNU Go's levels), or -1 for none")
        check_int(self, "ladder", lo=0)  # 0: no ladder
        check_int(self, "ladder_games", lo=0)
        check_int(self, "ladder_calibration_games", lo=2)
        if not -1.0 <= self.resign_threshold <= 1.0:
            raise ConfigError("resign_threshold", self.resign_threshold, "must be in [-1, 1] (-1: never resign)")


# --- the game and the network ------------------------------------------------------------------------------------
def make_game(cfg: Config, num_games: int):
    if cfg.env == "go":
        return Go(num_games, cfg.board_size, komi=cfg.komi, ko=cfg.ko)
    return Gomoku(num_games, cfg.board_size, cfg.win_length)


def make_network(cfg: Config) -> AlphaZeroNet:
    return AlphaZeroNet(cfg.board_size, make_game(cfg, 1).num_actions, cfg.num_blocks, cfg.filters, cfg.fc,
                        cfg.padding)


def initial_network(cfg: Config) -> AlphaZeroNet:
    net = make_network(cfg)
    if cfg.init_from:
        try:
            loaded = read_network(cfg.init_from, cfg.board_size)
        except ValueError as e:
            raise ConfigError("init_from", cfg.init_from, str(e)) from None
        if loaded.sizes != net.sizes:
            diff = ", ".join(f"--{k.replace('_', '-')} {v}" for k, v in loaded.sizes.items() if net.sizes[k] != v)
            raise ConfigError("init_from", cfg.init_from, f"is a network of other sizes; run with {diff}")
        net.load_state_dict(loaded.state_dict())
    return net


# --- evaluation --------------------------------------------------------------------------------------------------
def perfect_play(cfg: Config) -> Minimax | None:
    """The solver of the run's board when it is small enough to solve (at most 9 points), else None."""
    game = make_game(cfg, 1)
    return Minimax(game) if game.num_points <= 9 else None


def eval_player(cfg: Config, evaluate, simulations: int, opening_moves: int | None = None):
    """A network (its MCTS evaluation function) as an evaluation player: the most visited move after
    ``simulations``, τ 1 for --eval-opening-moves, and the run's Go search rules (--pass-after, --settle)."""
    return mcts_player(evaluate, simulations, leaves_per_round=cfg.leaves_per_round,
                       opening_moves=cfg.eval_opening_moves if opening_moves is None else opening_moves,
                       pass_after=cfg.pass_after, settle=cfg.settle, search=cfg.search,
                       max_considered=cfg.max_considered_actions)


def match_scores(cfg: Config, me, opponent, games: int, rng: np.random.Generator) -> np.ndarray:
    """Scores (1 win, ½ draw, 0 loss) of ``me`` over ``games`` games of the run's board, black in the first half."""
    return players.match_scores(lambda n: make_game(cfg, n), me, opponent, games, rng)


def vs_initial(run_dir: str, games: int = 32, simulations: int = 0, seed: int = 1, *, quiet: bool = False) -> dict:
    """Did the run in ``run_dir`` learn? Its final network against θ₀, the untrained network of the run's sizes
    (``make_network`` under the run's seed, a reference that never drifts), and both against a random player, with
    the run's own search settings: ``games`` games per match, colours alternating, ``simulations`` per move (0: the
    run's own), ``seed`` for the matches' move choices; on Go with --settle also the final network without it. The
    scores (a draw ½) by match, the row benchmarks/alphazero_vs_initial.py appends to its results."""
    cfg = Config(**saved_options(Config, run_dir))
    torch.manual_seed(cfg.seed)
    initial = make_network(cfg).eval()
    final = read_network(run_dir, cfg.board_size).eval()
    sims = simulations or cfg.num_simulations
    rng = np.random.default_rng(seed)

    def player(net, settle):
        return eval_player(dataclasses.replace(cfg, settle=settle), network_evaluator(net), sims)

    matches = [("final vs initial", player(final, cfg.settle), player(initial, cfg.settle)),
               ("initial vs random", player(initial, cfg.settle), random_player),
               ("final vs random", player(final, cfg.settle), random_player)]
    if cfg.env == "go" and cfg.settle:
        matches.append(("final without --settle vs random", player(final, False), random_player))
    row = dict(run_dir=str(run_dir), env=cfg.env, board_size=cfg.board_size, games=games, simulations=sims,
               settle=cfg.settle)
    for name, me, opponent in matches:
        t = time.perf_counter()
        row[name] = float(match_scores(cfg, me, opponent, games, rng).mean())
        if not quiet:
            print(f"{name}: {row[name]:.3f} of {games} games ({time.perf_counter() - t:.0f} s)", flush=True)
    return row


class Evaluator:
    """f_θ with search against the previous evaluated network (Elo), a random player, plain MCTS with random
    rollouts (Gomoku larger than 3×3: at the network's simulations, and the --ladder rungs of fixed Elo, on which
    the network gets its anchored Elo) and perfect play (boards of at most 9 points)."""

    def __init__(self, cfg: Config, net: AlphaZeroNet, device: str):
        self.cfg, self.net, self.device = cfg, net, device
        self.previous = copy.deepcopy(net.state_dict())  # the network of the last evaluation (at first: θ_0)
        self.elo = 0.0  # θ_0 is rated 0, as the book
        self.rng = np.random.default_rng(cfg.seed + 99_991)
        self.sims = cfg.evaluation_simulations()
        self.sgf_dir, self.warned, self.evaluations = None, False, 0
        self.minimax = perfect_play(cfg)
        self._reachable = None
        rungs = tuple(p for p in cfg.ladder if p > 0) if cfg.env == "gomoku" and self.minimax is None else ()
        self.ladder = Ladder(lambda n: make_game(cfg, n), board_name(cfg.board_size, cfg.win_length), rungs,
                             cfg.ladder_games or cfg.eval_games, self.rng, leaves_per_round=cfg.leaves_per_round,
                             opening_moves=cfg.eval_opening_moves, calibration_games=cfg.ladder_calibration_games,
                             log=None if cfg.quiet else lambda msg: print(msg, flush=True)) if rungs else None
        self.run_dir = None  # where a ladder calibration measured by this run is written (train sets it)

    def _evaluate_fn(self, state: dict):
        """The MCTS evaluation function of the network with weights ``state``."""
        net = make_network(self.cfg).to(self.device)
        net.load_state_dict(state)
        return network_evaluator(net, self.device)

    def _player(self, evaluate, opening_moves: int | None = None):
        return eval_player(self.cfg, evaluate, self.sims, opening_moves)

    def _match(self, me, opponent, games: int) -> np.ndarray:
        return match_scores(self.cfg, me, opponent, games, self.rng)

    def __call__(self, k: int) -> dict:
        cfg, current = self.cfg, {n: t.detach().clone() for n, t in self.net.state_dict().items()}
        self.evaluations = k
        evaluate = self._evaluate_fn(current)  # one network for every game of this evaluation
        me = self._player(evaluate)
        vs_previous = self._match(me, self._player(self._evaluate_fn(self.previous)), cfg.eval_games)
        rating = self.elo  # the new network starts at the previous one's rating, which is settled
        for score in vs_previous:
            rating = elo_update(rating, self.elo, score)
        self.elo, self.previous = rating, current
        out = {"elo": self.elo, "score_vs_previous": float(vs_previous.mean()),
               "win_rate_vs_random": float((self._match(me, random_player, cfg.eval_games) == 1).mean())}
        if cfg.env == "gomoku" and self.minimax is None:
            rollouts = rung_player(self.sims, self.rng, leaves_per_round=cfg.leaves_per_round,
                                   opening_moves=cfg.eval_opening_moves)  # plain MCTS, as the ladder's rungs
            out["win_rate_vs_mcts"] = float((self._match(me, rollouts, cfg.eval_games) == 1).mean())
        if self.ladder is not None:  # win_rate_vs_mcts<playouts> per rung and anchored_elo
            out.update(self.ladder.evaluate(me, vs_previous, self.run_dir))
        if cfg.env == "go":
            for level in sorted({level for level in cfg.gnugo_level if level >= 0}):
                out.update(self.against_gnugo(evaluate, level))
            if any(k.startswith("gnugo_forfeits_") for k in out):
                out["gnugo_forfeits"] = sum(v for k, v in out.items() if k.startswith("gnugo_forfeits_"))
                out["gnugo_disputed"] = sum(v for k, v in out.items() if k.startswith("gnugo_disputed_"))
        if self.minimax is not None:  # against perfect play the first move varies already: τ 0 from the start
            out.update(self.against_perfect_play(self._player(evaluate, opening_moves=0), evaluate))
        return out

    def against_perfect_play(self, me, evaluate, repeats: int = 2) -> dict:
        """Games against the minimax player from every first move, both colours (``repeats`` times each), and the
        share of reachable decided positions where the raw network's value has the sign of the minimax value."""
        cfg, perfect = self.cfg, self.minimax.player()
        A = make_game(self.cfg, 1).num_points
        scores = []
        for colour in (1, -1):
            for first in range(A):
                game = make_game(cfg, repeats)
                game.step(np.full(repeats, first))
                black, white = (me, perfect) if colour == 1 else (perfect, me)
                winners = play_match(game, black, white, self.rng)
                scores.extend(winners * colour)
        scores = np.asarray(scores)
        if self._reachable is None:
            self._reachable = self.minimax.reachable()
            self._truth = self.minimax.value(self._reachable)
        _, v = evaluate(self._reachable)
        decided = self._truth != 0
        return {"minimax_wins": int((scores == 1).sum()), "minimax_draws": int((scores == 0).sum()),
                "minimax_losses": int((scores == -1).sum()),
                "value_sign_agreement": float((np.sign(v[decided]) == self._truth[decided]).mean())}

    def against_gnugo(self, evaluate, level: int) -> dict:
        """Games against GNU Go at ``level`` through GTP, refereed under our rules (recipes/gtp_referee.py): the
        win rate, an Elo relative to GNU Go at that level, and the moves either side played that our rules refuse
        (forfeits; there should be none)."""
        from modules.gtp import EngineClient, GTPClient, GTPEngine, gnugo_command, play_game

        cfg = self.cfg
        command = gnugo_command(level, superko=cfg.ko == "positional")
        if not command:
            if not self.warned:
                print("GNU Go is not installed (apt-get install -y gnugo, or scripts/setup.sh as root): "
                      "evaluation against it skipped", file=sys.stderr)
                self.warned = True
            return {}
        engine = GTPEngine(evaluate, self.sims, board_size=cfg.board_size,
                           komi=cfg.komi, ko=cfg.ko, leaves_per_round=cfg.leaves_per_round, has_network=True,
                           seed=int(self.rng.integers(2**31)), pass_after=cfg.pass_after,
                           settle=cfg.settle, search=cfg.search)
        wins, forfeits, disputed = 0, 0, 0
        for i in range(cfg.gnugo_games):
            ours, theirs = EngineClient(engine, "alphazero"), GTPClient(command, name=f"gnugo-{level}")
            try:
                black, white = (ours, theirs) if i % 2 == 0 else (theirs, ours)
                record = play_game(black, white, cfg.board_size, cfg.komi, cfg.ko, 3 * cfg.board_size ** 2)
            finally:
                theirs.close()
            wins += record["result"][:1] == ("B" if i % 2 == 0 else "W")
            forfeits += record["result"].endswith("+F")
            disputed += bool(record["disputed_by"])  # GNU Go's own count names the other winner
            if self.sgf_dir is not None:
                self.sgf_dir.mkdir(parents=True, exist_ok=True)
                (self.sgf_dir / f"eval{self.evaluations:04d}_gnugo{level}_game{i}.sgf").write_text(record["sgf"])
        n = cfg.gnugo_games
        # Elo relative to GNU Go at this level, from the win rate (½ a win added to each side: finite at 0 and n)
        return {f"win_rate_vs_gnugo_level{level}": wins / max(n, 1),
                f"elo_vs_gnugo_level{level}": 400 * np.log10((wins + 0.5) / (n - wins + 0.5)),
                f"gnugo_forfeits_level{level}": forfeits, f"gnugo_disputed_level{level}": disputed}

    def state_dict(self) -> dict:
        return {"previous": self.previous, "elo": self.elo, "rng": self.rng.bit_generator.state,
                **({"ladder": self.ladder.state_dict()} if self.ladder is not None else {})}

    def load_state_dict(self, state: dict) -> None:
        self.previous, self.elo = state["previous"], state["elo"]
        self.rng.bit_generator.state = state["rng"]
        if self.ladder is not None and "ladder" in state:  # the calibration and the game record so far
            self.ladder.load_state_dict(state["ladder"])


@dataclass
class Counters:
    """What the learner counts between rounds (checkpointed)."""

    games: int = 0
    steps_carry: float = 0.0  # the fraction of a learner step owed from earlier rounds
    winner_min_values: list = dataclasses.field(default_factory=list)  # resignation calibration (Go)
    seconds: float = 0.0  # spent in learner steps


# --- the run -----------------------------------------------------------------------------------------------------
def train(cfg: Config) -> dict:
    cfg.validate()
    seed_everything(cfg.seed)
    device = resolve_device(cfg.device)
    net = initial_network(cfg).to(device)
    network = TensorDictModule(net, in_keys=["observation"], out_keys=["logits", "state_value"])
    loss_module = AlphaZeroLoss(network)
    optim = torch.optim.SGD(net.parameters(), lr=cfg.lr, momentum=cfg.momentum, weight_decay=cfg.weight_decay)
    schedule = torch.optim.lr_scheduler.MultiStepLR(optim, milestones=list(cfg.lr_milestones), gamma=0.1)
    buffer = position_buffer(cfg.replay_capacity, cfg.batch_size)
    resignation = Resignation(cfg.resign_threshold, cfg.resign_after, cfg.resign_playout_fraction,
                              enabled=cfg.env == "go" and cfg.resign_threshold > -1)
    evaluator = Evaluator(cfg, net, device)
    learner = Counters()
    with (ray_session(cfg.ray_address, quiet=cfg.quiet),
          Trainer("alphazero", cfg, evaluate=evaluator, metric="elo",
                  curves=("train/loss_policy", "train/loss_value")) as tr):
        source = SelfPlaySource(cfg, make_game, make_network, network=net, resignation=resignation,
                                device=device)
        tr.track(network=net, optim=optim, schedule=schedule, buffer=buffer, evaluator=evaluator, source=source,
                 resignation=Attributes(resignation, "threshold"),
                 learner=Attributes(learner, "games", "steps_carry", "winner_min_values", "seconds"))
        sgf_dir = evaluator.sgf_dir = tr.dir / "sgf"
        evaluator.run_dir = tr.dir
        for games in tr.batches(source):
            buffer.extend(games.positions)
            learner.games += len(games.winners)
            _save_sgf(sgf_dir, source.rounds, games.sgf)
            if resignation.enabled:  # calibrate the threshold on the winners of played-out games
                learner.winner_min_values = (learner.winner_min_values + games.winner_min_values)[-500:]
                resignation.calibrate(learner.winner_min_values)
            if learner.games < cfg.min_games:
                continue
            learner.steps_carry += games.positions.shape[0] * cfg.sample_reuse / cfg.batch_size
            steps, learner.steps_carry = int(learner.steps_carry), learner.steps_carry - int(learner.steps_carry)
            net.train()
            t0 = time.perf_counter()
            # ---- the update: l = −πᵀ log p + (z − v)², SGD with momentum and weight decay --------------------
            for _ in range(steps):
                batch = augment(buffer.sample(), cfg.board_size).to(device)
                out = loss_module(batch)
                loss = out["loss_policy"] + out["loss_value"]
                tr.check_finite(loss)
                gradient_step(optim, loss, net.parameters(), None)
                schedule.step()
                tr.updates += 1
            learner.seconds += time.perf_counter() - t0
            if steps:
                tr.log({"train/loss_policy": out["loss_policy"].item(), "train/loss_value": out["loss_value"].item(),
                        "train/policy_top1": out["policy_top1"].item(), "self_play/games": learner.games,
                        "self_play/mean_length": float(games.lengths.mean()), "lr": optim.param_groups[0]["lr"],
                        "resign/threshold": resignation.threshold})
        stats = source.stats()
        summary = tr.finish(games=learner.games, learner_steps=tr.updates, buffer_positions=len(buffer),
                            learner_steps_per_s=round(tr.updates / learner.seconds, 2) if learner.seconds else None,
                            resign_threshold=resignation.threshold if resignation.enabled else None, **stats,
                            **_perfect_play_summary(tr), **_ladder_summary(tr, evaluator))
        _plot_win_rates(tr)
        return summary


def _save_sgf(directory: Path, round_index: int, records: list[str]) -> None:
    """The first game of each actor, every 10th round: a sample of self-play for a reader to replay."""
    if round_index % 10 != 1 or not records:
        return
    directory.mkdir(parents=True, exist_ok=True)
    for i, text in enumerate(records):
        (directory / f"selfplay_round{round_index:05d}_actor{i}.sgf").write_text(text)


def _ladder_summary(tr: Trainer, evaluator: Evaluator) -> dict:
    """The last evaluation on the MCTS ladder: the network's anchored Elo, and each rung's fixed Elo and win rate."""
    if not tr.eval_extras or "anchored_elo" not in tr.eval_extras[-1][1]:
        return {}
    last, ladder = tr.eval_extras[-1][1], evaluator.ladder
    return {"anchored_elo": last["anchored_elo"], "anchored_elo_se": last["anchored_elo_se"],
            "vs_mcts_ladder": {str(p): {"elo": ladder.calibration["ratings"][str(p)],
                                        "win_rate": last[f"win_rate_vs_mcts{p}"]} for p in ladder.rungs},
            "mcts_ladder_calibration": ladder.source}


def _perfect_play_summary(tr: Trainer) -> dict:
    if not tr.eval_extras or "minimax_wins" not in tr.eval_extras[-1][1]:
        return {}
    last = tr.eval_extras[-1][1]
    return {"vs_minimax": {k: last[f"minimax_{k}"] for k in ("wins", "draws", "losses")},
            "value_sign_agreement": last["value_sign_agreement"]}


def _plot_win_rates(tr: Trainer) -> Path | None:
    """win_rates.png: each reference opponent's win rate (and the score against perfect play) over the run."""
    if not tr.eval_extras:
        return None
    from recipes.common.plots import plt

    keys = [k for k in tr.eval_extras[-1][1] if k.startswith(("win_rate", "score"))]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for key in keys:
        ax.plot([f for f, _ in tr.eval_extras], [m.get(key, np.nan) for _, m in tr.eval_extras], marker="o",
                markersize=3, label=key.replace("_", " "))  # nan: a key that earlier evaluations lack (resumed)
    if "minimax_losses" in tr.eval_extras[-1][1]:
        games = [sum(m[f"minimax_{k}"] for k in ("wins", "draws", "losses")) for _, m in tr.eval_extras]
        ax.plot([f for f, _ in tr.eval_extras],
                [1 - m["minimax_losses"] / n for (_, m), n in zip(tr.eval_extras, games)],
                marker="s", markersize=3, label="not lost vs perfect play")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("self-play positions")
    ax.set_title(f"alphazero on {tr.cfg.env} {tr.cfg.board_size}x{tr.cfg.board_size}, seed {tr.cfg.seed}")
    ax.grid(alpha=0.3)
    elo = []
    if "anchored_elo" in tr.eval_extras[-1][1]:  # Elo points, on an axis of their own
        twin = ax.twinx()
        elo = twin.plot([f for f, _ in tr.eval_extras], [m.get("anchored_elo", np.nan) for _, m in tr.eval_extras],
                        "k--^", markersize=3, label="anchored Elo (right axis)")
        twin.set_ylabel("Elo above pure MCTS-1000")
    ax.legend(handles=ax.get_legend_handles_labels()[0] + elo, fontsize=8)
    fig.tight_layout()
    path = tr.dir / "win_rates.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


if __name__ == "__main__":
    main(Config, train, description=__doc__)
