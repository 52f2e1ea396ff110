# The main job: `repro run pipeline.yaml` (profile `quick` unless --profile).
experiments:
  - experiments/walkers.yaml
  - experiments/kiln.yaml
profiles: [smoke, quick, paper]
default_profile: quick
report: report/
