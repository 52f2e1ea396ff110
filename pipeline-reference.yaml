# The kiln's paper-scale reference cell (issue #10), apart from the main job:
#   repro run pipeline-reference.yaml     (≈ 10¹¹ particle-steps; --dry-run estimates it)
# Its report goes to report-reference/.
experiments:
  - experiments/kiln_reference.yaml
profiles: [reference]
default_profile: reference
report: report-reference/
