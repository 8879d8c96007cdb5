# fpj uncertainty model, a what-if: the seam's friction variation grows with the zone
# temperature, a(T_z) = a_240 * exp((T_z - 240 degC) / T_e), T_e = 150 K, at most 50 %
# (fpj_sim.core.plant.SeamDisturbance.friction_amplitude; docs/sim.md, "How T_e was measured").
# `fpj-campaign --monte-carlo N --uncertainty friction_growth` welds every row N times on that
# plant. The amplitudes at 240 degC stay the calibrated ones (T_e = 0); the calibrated what-if,
# with each combination's amplitude scaled again, is
# `python scripts/calibrate_plant.py --disturbances DIR --friction-temperature-scale-k 150`
# (it rewrites the material database; `git checkout` restores it).
description: >-
  What-if: the friction variation grows by e per 150 K of zone temperature above 240 degC
  (capped at 50 %), the calibrated amplitudes at 240 degC; not the committed plant.
parameters:
  - name: friction_temperature_scale
    path: plant.friction_temperature_scale_k
    distribution: fixed
    mode: value
    value: 150.0
    source: >-
      what-if of docs/sim.md ("How T_e was measured"): the paper's sigma_TF doubles from 220 to
      260 degC at 450-750 mm/min (Table 4); a variation relative to the power alone gives
      x1.3-1.5; T_e = 150 K is the strongest growth of the scan with which the system
      identification still returns Table 2
