site_name: adaworld-robot
site_description: How well a learned world model lets a robot plan from pixels (VP² tasks, AdaWorld 64×64)
docs_dir: docs
theme:
  name: material
  features: [navigation.sections, content.code.copy]
markdown_extensions: [tables, toc, admonition, pymdownx.superfences]
nav:
  - Home: index.md
  - Environments: environments.md
  - Datasets and task sets: datasets.md
  - Models and training: models.md
  - Evaluation: evaluation.md
  - Evaluate your own model: your-model.md
  - Scale-out: scale-out.md
  - Results: results.md
  - Benchmarks: benchmarks.md
  - Decisions:
      - decisions/index.md
      - decisions/robosuite-push-v2.md
      - decisions/robosuite-push-v1-gap.md
      - decisions/robodesk-scoring.md
      - decisions/robodesk-parity.md
      - decisions/models.md
      - decisions/robodesk-env.md
      - decisions/robodesk-scripts.md
      - decisions/metaworld.md
  - Campaigns:
      - campaigns/vp2-sampler.md
      - campaigns/vp2-sampler-sittings.md
validation:  # with --strict (the test suite), each of these fails the build
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
