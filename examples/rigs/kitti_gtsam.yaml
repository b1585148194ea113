# Rig of ../shared/data/gtsam_kitti (SOURCES.md section 1): the KITTI OXTS RT3003 IMU and "GPS" that
# gtsam ships for its IMUKittiExampleGPS example, from those files and that example only.
# - Import: the positions are local x, y, z [m] without a geodetic origin. The KITTI raw drives were
#   recorded in Karlsruhe; the origin below (49.0 N, 8.4 E, 115 m) is that city, not a published
#   point, and is given to `fgnav import --local-origin 49.0,8.4,115`. Using it as the rig's origin
#   too makes fgnav's ENU the file's frame (axes taken as east, north, up). Kilometres of error in
#   it change the modelled gravity by about 1e-5 m/s^2 and the Earth rate's direction by well under
#   a degree, below this IMU's noise.
# - Mounting: KittiEquivBiasedImu_metadata.txt gives the body pose of the IMU as the identity, and
#   its axes are x forward, y left, z up (gravity +9.8 on z at rest): body FLU, no rotation.
# - IMU noise from the same file, as gtsam's example uses it (continuous-time sigmas):
#   AccelerometerSigma 0.01 m/s^2/sqrt(Hz), GyroscopeSigma 1.75e-4 rad/s/sqrt(Hz);
#   AccelerometerBiasSigma 1.67e-4 and GyroscopeBiasSigma 2.91e-6 per IMU step of 0.01004 s
#   (the example's bias factor is sqrt(steps) times them): random walks 1.67e-4 / sqrt(0.01004 s) =
#   1.67e-3 m/s^3/sqrt(Hz) and 2.91e-6 / sqrt(0.01004 s) = 2.90e-5 rad/s^2/sqrt(Hz).
#   Residual biases: the example's initial bias sigmas, 0.1 m/s^2 and 5e-5 rad/s (10.3 deg/h).
# - GNSS: the example's position noise, precision 1/0.07 per axis: sigma sqrt(0.07) = 0.265 m. The
#   "GPS" is the OXTS INS/GNSS output at 1 Hz (SOURCES.md), the positions of the unit itself: zero
#   lever arm. No velocity.
# - A car: its GNSS course is its heading, and the wheeled-vehicle constraint applies (on for
#   vehicle: ground). The unit's position relative to the rear axle is not in these files: the
#   constraint is taken at the IMU, its sigmas estimated from the drive like every noise group.
schema_version: 1
origin: {lat_deg: 49.0, lon_deg: 8.4, h_m: 115.0}
vehicle: ground
imu:
  mounting_rpy_deg: [0, 0, 0]
  earth_rotation: true
  time_offset_s: 0.0
  accelerometer_noise_density: 0.01
  accelerometer_random_walk: 1.67e-3
  gyroscope_noise_density: 1.75e-4
  gyroscope_random_walk: 2.90e-5
  accelerometer: {misalignment: [0, 0, 0], scale: [1, 1, 1], bias_m_s2: [0, 0, 0], residual_bias_sigma_m_s2: 0.1}
  gyroscope: {misalignment: [0, 0, 0], scale: [1, 1, 1], bias_deg_s: [0, 0, 0], residual_bias_sigma_deg_h: 10.3}
gnss:
  lever_arm_m: [0.0, 0.0, 0.0]
  sigma_pos_m: [0.265, 0.265, 0.265]
  sigma_vel_m_s: [0.1, 0.1, 0.1]
  use_velocity: false
  time_offset_s: 0.0
  robust: {loss: huber, threshold: 3.0}
stations: []
calibration: {}
