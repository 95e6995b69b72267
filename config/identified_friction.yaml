# Joint friction model (SI units), read by controller.friction_model.file
type: joint_friction
joints:
  joint_1:
    coulomb_nm: 0.4000802885253727
    viscous_nm_s_per_rad: 0.039116514050742866
    coulomb_nm_std: 0.00017716367614815134
    viscous_nm_s_per_rad_std: 0.001657840821179769
  joint_2:
    coulomb_nm: 0.4000034757577254
    viscous_nm_s_per_rad: 0.03716571367950586
    coulomb_nm_std: 0.0004449027294309116
    viscous_nm_s_per_rad_std: 0.02098559363913482
  joint_3:
    coulomb_nm: 0.2401072726303117
    viscous_nm_s_per_rad: 0.028750494369976586
    coulomb_nm_std: 9.774282543423679e-05
    viscous_nm_s_per_rad_std: 0.000920733379939958
  joint_4:
    coulomb_nm: 0.07999283986152021
    viscous_nm_s_per_rad: 0.010069991291034735
    coulomb_nm_std: 5.932018620112525e-06
    viscous_nm_s_per_rad_std: 6.341283918572244e-05
  joint_5:
    coulomb_nm: 0.0799968775821641
    viscous_nm_s_per_rad: 0.010003674757657378
    coulomb_nm_std: 4.044608088618856e-06
    viscous_nm_s_per_rad_std: 4.1044422279932954e-05
  joint_6:
    coulomb_nm: 0.039992296614225986
    viscous_nm_s_per_rad: 0.010056959279923278
    coulomb_nm_std: 3.449097117110311e-06
    viscous_nm_s_per_rad_std: 2.6239039601003585e-05
