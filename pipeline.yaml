# The main job: `repro run pipeline.yaml` (profile `quick` unless --profile).
experiments:
  - experiments/walkers.yaml
  - experiments/kiln.yaml
  - experiments/kiln_calibration.yaml
  - experiments/stirrer.yaml
  - experiments/kruyt.yaml
  - experiments/azema.yaml
profiles: [smoke, quick, paper]
default_profile: quick
report: report/
