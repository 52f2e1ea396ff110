# The main job: `repro run pipeline.yaml` (profile `quick` unless --profile).
experiments:
  - experiments/walkers.yaml
profiles: [smoke, quick, paper]
default_profile: quick
report: report/
