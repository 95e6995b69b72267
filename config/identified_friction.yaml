# Joint friction model (SI units), read by controller.friction_model.file
type: joint_friction
joints:
  joint_1:
    coulomb_nm: 0.40007428922129884
    viscous_nm_s_per_rad: 0.039169685536757794
    coulomb_nm_std: 0.0001770898308186413
    viscous_nm_s_per_rad_std: 0.0016569792833280388
  joint_2:
    coulomb_nm: 0.4000263135140229
    viscous_nm_s_per_rad: 0.035960289038994814
    coulomb_nm_std: 0.0004404060780398941
    viscous_nm_s_per_rad_std: 0.020770081300750472
  joint_3:
    coulomb_nm: 0.24010276774238318
    viscous_nm_s_per_rad: 0.028781488567233046
    coulomb_nm_std: 9.695394721575291e-05
    viscous_nm_s_per_rad_std: 0.0009133484839739293
  joint_4:
    coulomb_nm: 0.07999141542983677
    viscous_nm_s_per_rad: 0.010084205987217229
    coulomb_nm_std: 5.897536810118082e-06
    viscous_nm_s_per_rad_std: 6.304421227027956e-05
  joint_5:
    coulomb_nm: 0.07999677063098126
    viscous_nm_s_per_rad: 0.010003054683408263
    coulomb_nm_std: 3.991134721678101e-06
    viscous_nm_s_per_rad_std: 4.049552007704513e-05
  joint_6:
    coulomb_nm: 0.03999082413068604
    viscous_nm_s_per_rad: 0.010067491411996414
    coulomb_nm_std: 3.4749623157238845e-06
    viscous_nm_s_per_rad_std: 2.6431637222123624e-05
