# Parameters of the tj_estimator node (fpj_thermal); see docs/thermal.md.
tj_estimator:
  ros__parameters:
    material: pehd_6082            # preset until a WeldJob names one
    cells_per_layer: 50            # section 7.1
    backing_thickness_mm: 20.0     # steel backing plate (docs/thermal.md)
    latent_heat: true              # melting as an apparent c_p peak
    contact_resistance_m2k_w: 0.0  # ideal contact (paper)
    update_period_s: 0.1           # 10 Hz
    stale_after_s: 0.25            # T_F older than this: held and flagged
    target_joining_temperature_c: .nan   # NaN: use the WeldJob's target / off
    target_melt_depth_mm: .nan
    publish_profile: true
    fdm_backend: compiled          # Numba kernel; numpy: the reference (same results)
