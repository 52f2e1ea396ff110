# One paper-scale kiln cell (issue #10): 3D, Fr = 1, J = 30 %, R/r̄ = 40,
# L/R = 2, 40 revolutions, κ = 2×10⁴, Δt = Δt_crit/30 — the paper's values
# (the study's defaults), ≈ 10¹¹ particle-steps. Run by
# `repro run pipeline-reference.yaml`, not by the main job. Compared in its
# report with Fig. 5 (⟨c⟩ from 0.25 to 0.220–0.225 at n = 40), A.6 (D/R²
# within ×1.5 of 1.4×10⁻³), Fig. 9 (S in (0, 0.6]) and Table 1 (rolling/
# cataracting). Thresholds as frozen in experiments/kiln.yaml.
name: kiln_reference
study: rotary_kiln
description: The paper's Fr = 1, J = 30 % 3D cell at full scale.
parameters:
  regime_rolling_below: 0.000253
  regime_cataracting_above: 0.000506
grid:
  zip:
    dim: [3]
    Fr: [1.0]
    J: [0.3]
profiles:
  reference: {}
stages: [simulate, analyse, aggregate]
