# fpj uncertainty model: how the plant of a weld may differ from the calibrated simulated machine.
# Used by `fpj-campaign --monte-carlo N` (docs/robustness.md explains every line).
#
# Each parameter names a field of the plant by its path:
#   machine.<field>...   fpj_sim.core.config.MachineConfig (force dynamics, sensors, ambient)
#   material.<field>...  fpj_sim.core.materials.MaterialPreset of the weld's material
#   plant.<field>        fpj_sim.core.plant.PlantParams of the weld's material (physical plant)
# and a distribution: normal (mean, std, optional low/high truncation), uniform (low, high),
# lognormal (median, sigma of the log), triangular (low, peak, high) or fixed (value: every weld
# the same, a what-if plant).
# mode: factor multiplies the calibrated value (mean 1, std 0.05 = ±5 %); mode: value replaces it.
# kind: tms_dropouts draws WLAN drop-outs of the TMS as a Poisson process over the feed.
# Every parameter of a weld is drawn from its own generator seeded by (weld seed, name), so a
# draw is reproducible alone and does not depend on the row, the set-point or the worker.
description: >-
  Shop-floor spread around the calibrated machine: heat partition, thermal mass and loss of the
  physical plant, the seam's friction variation (amplitude, correlation length), ambient,
  torque law, stiffness, force dynamics and run-out, sensor quality, WLAN
  drop-outs.
parameters:
  # --- thermal plant (the physical plant, fpj_sim.core.plant.PlantParams) --------------------
  - name: heat_partition
    path: plant.heat_into_sheet
    distribution: normal
    mode: factor
    mean: 1.0
    std: 0.03
    low: 0.9
    high: 1.1
    source: >-
      share of the friction power that goes into the sheet (surface state, oxide, tool wear);
      the identification alone scatters c1, its lumped counterpart in eq. (7), by 4-6 % on the
      physical plant (docs/sysid.md): 3 % (1 sigma), bounded so the share stays below 1
  - name: zone_capacity
    path: plant.zone_capacity_j_k
    distribution: normal
    mode: factor
    mean: 1.0
    std: 0.05
    low: 0.85
    high: 1.15
    source: >-
      heated thermal mass under the tool (sheet thickness within EN 485-4 tolerances, clamping);
      sets the time constant tau of eq. (7), whose identification scatters by 2.5-3.6 %
      (docs/sysid.md): 5 % (1 sigma)
  - name: zone_loss
    path: plant.zone_loss_w_k
    distribution: normal
    mode: factor
    mean: 1.0
    std: 0.05
    low: 0.85
    high: 1.15
    source: >-
      heat loss of the friction zone to the plastic and the backing plate (contact, clamping
      pressure): 5 % (1 sigma)
  - name: friction_variation
    path: plant.friction_variation
    distribution: normal
    mode: factor
    mean: 1.0
    std: 0.2
    low: 0.5
    high: 1.5
    source: >-
      amplitude of the friction variation along the seam (surface and clamping tolerances,
      section 1 and ref. [5]); calibrated once against Table 4 (docs/sim.md), 20 % (1 sigma)
      between batches
  - name: friction_correlation
    path: plant.friction_correlation_mm
    distribution: uniform
    mode: factor
    low: 0.5
    high: 2.0
    source: >-
      correlation length of that variation (calibrated 20 mm; 50 mm matched Table 4 worse,
      docs/sim.md): a factor 0.5-2
  - name: ambient
    path: machine.ambient_c
    distribution: normal
    mode: value
    mean: 22.0
    std: 1.0
    low: 20.0
    high: 24.0
    source: >-
      hall temperature around the paper's 22 degC (section 4.2), 20-24 degC; eq. (7) weighs it
      with c4 = 10.8, so 1 K ambient is about 11 K of T_F at equal power
  # --- torque and force ---------------------------------------------------------------------
  - name: mu
    path: material.mechanics.friction_coefficient_cold
    distribution: normal
    mode: factor
    mean: 1.0
    std: 0.05
    low: 0.85
    high: 1.15
    source: torque law M = (2/3) mu(T) F_a R; surface roughness and lubrication of the sheet, 5 %
  - name: softening
    path: material.mechanics.softening_exponent
    distribution: uniform
    mode: factor
    low: 0.9
    high: 1.1
    source: Johnson-Cook softening exponent m of the alloy batch, ±10 %
  - name: stiffness
    path: material.mechanics.stiffness_cold_n_per_mm
    distribution: normal
    mode: factor
    mean: 1.0
    std: 0.06
    low: 0.8
    high: 1.2
    source: >-
      plunge stiffness scales with the yield strength; EN 485-2 allows R_p0.2 of 6082-T6 from
      250 MPa, mill certificates lie around 260-310 MPa: 6 % (1 sigma)
  - name: dead_time
    path: machine.force.dead_time_s
    distribution: uniform
    mode: value
    low: 0.06
    high: 0.10
    source: dead time of the CNC axis and the dynamometer chain, 80 ms calibrated (docs/sim.md), ±20 ms
  - name: force_pole
    path: machine.force.pole1_tau_s
    distribution: normal
    mode: factor
    mean: 1.0
    std: 0.1
    low: 0.8
    high: 1.2
    source: slow pole of the depth-to-force dynamics (machine and fixture compliance), 10 %
  - name: runout
    path: machine.force.runout_amplitude_mm
    distribution: uniform
    mode: value
    low: 0.05
    high: 0.09
    source: >-
      axial run-out of the tool face (tool clamping, wear); 0.05-0.09 mm spans the paper's
      sigma_Fa of 190-330 N (Table 4), around the calibrated tool's 0.0729 mm
  # --- sensors ------------------------------------------------------------------------------
  - name: tc_noise
    path: machine.sensors.thermocouple_noise_c
    distribution: uniform
    mode: value
    low: 0.2
    high: 0.5
    source: noise of the in-tool thermocouple and TMS, 0.3 K calibrated
  - name: tc_tau
    path: machine.sensors.thermocouple_tau_s
    distribution: uniform
    mode: value
    low: 0.03
    high: 0.10
    source: response time of the in-tool thermocouple (mounting, contact), 50 ms calibrated
  - name: force_noise
    path: machine.sensors.force_noise_n
    distribution: uniform
    mode: value
    low: 10.0
    high: 25.0
    source: dynamometer noise, 15 N calibrated
  - name: wlan_jitter
    path: machine.sensors.tms_jitter_mean_s
    distribution: uniform
    mode: value
    low: 0.003
    high: 0.015
    source: mean WLAN latency jitter of the TMS link, 6 ms calibrated
  - name: tms_dropouts
    kind: tms_dropouts
    rate_per_min: 2.0
    horizon_s: 120.0
    duration_s: [0.05, 0.5]
    source: >-
      WLAN drop-outs of the rotating TMS: on average 2 per minute of feed, 50-500 ms each (the
      fault campaign shows the controllers hold through 1 s)
