site_name: hrm-gym
site_description: Obstacle avoidance for planar hyper-redundant (snake) arms, a Gymnasium environment, the equivalent-links planner and Stable-Baselines3 agents.
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
nav:
  - Home: index.md
  - Environment: environment.md
  - Method and planner: method.md
  - Agents: agents.md
  - Suites: suites.md
  - Speed: benchmarks.md
  - Ray: ray.md
  - Security: security.md
  - Changelog: changelog.md
  - API reference:
      - hrm_gym: api/hrm_gym.md
      - baselines: api/baselines.md
      - agents: api/agents.md
not_in_nav: |
  results/**
