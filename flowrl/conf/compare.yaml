# flowrl-compare: the pre-registered comparison of a sweep's inputs over seeds (Welch's t-tests, Holm, verdicts).
#   flowrl-compare sweep_dir=multirun/decisive plan=plan.yaml        # writes multirun/decisive/compare/compare.{md,json}
#   flowrl-compare sweep_dir=multirun/decisive plan=plan.yaml out=docs/results/decisive/compare
defaults:
  - override hydra/job_logging: stdout   # no log file in the working directory
  - _self_

sweep_dir: ???    # the flowrl-train multirun directory of the final runs, each evaluated by flowrl-eval
plan: ???         # the plan YAML (setting, seeds, comparisons, claims; format in flowrl/analysis/plan.py)
out: null         # output directory; null: <sweep_dir>/compare

hydra:
  run:
    dir: .
  output_subdir: null
  help:
    app_name: flowrl-compare
    header: |
      flowrl-compare: the pre-registered statistical comparison of a flowrl-train sweep (compare.md, compare.json).
        flowrl-compare sweep_dir=<multirun dir> plan=<plan.yaml> [out=<dir>]
    template: |
      ${hydra.help.header}
      == Config ==
      $CONFIG
