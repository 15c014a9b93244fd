site_name: Art of RL recipes
site_description: Every algorithm of The Art of Reinforcement Learning as a runnable, tested TorchRL recipe.
docs_dir: docs
site_dir: site
strict: true
# file:// viewing works too: links end in .html rather than folders
use_directory_urls: false

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  language: en
  features:
    - navigation.sections
    - navigation.expand
    - navigation.top
    - navigation.footer
    - toc.follow
    - toc.integrate
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo
      accent: indigo
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      primary: indigo
      accent: indigo
      toggle:
        icon: material/brightness-4
        name: Light mode

extra_css:
  - stylesheets/extra.css

markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - attr_list
  - md_in_html
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight:
      anchor_linenums: false
  - pymdownx.inlinehilite

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Recipes by chapter:
      - "Ch. 2-5: tabular methods": part1-tabular.md
      - "Ch. 6-8: value-based": part2-value-based.md
      - "Ch. 9-11: policy gradients": part3-policy-gradient.md
      - "Ch. 12: distributed PPO": part4-distributed-ppo.md
      - "Ch. 13: curiosity (RND)": part4-curiosity.md
      - "Ch. 14: AlphaZero": part4-alphazero.md
  - Using the code:
      - Swapping components: swapping.md
      - Design: design.md
  - Measurements:
      - Results: results.md
      - Benchmarks: benchmarks.md
  - Differences from the book: differences.md
  - Changelog: changelog.md
