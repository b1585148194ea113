# Rig of ../shared/data/robot_localization/test1.bag and its ROS 2 MCAP / sqlite3 copies
# (SOURCES.md section 5), from the log's own documentation only:
# - Mounting: the upstream test launch publishes base_link -> imu_link as
#   `static_transform_publisher 0 -0.3 0.52 -1.570796327 0 1.570796327` (x y z yaw pitch roll), i.e.
#   body_R_imu = Rz(-90 deg) Ry(0) Rx(90 deg): mounting_rpy_deg [90, 0, -90] (Z-Y-X roll, pitch, yaw).
#   base_link is REP-103 FLU.
# - IMU noise from the message covariances: angular_velocity_covariance 4e-4 (rad/s)^2 and
#   linear_acceleration_covariance 9.6e-3 (m/s^2)^2 per sample at 30 Hz, as densities
#   sigma / sqrt(30 Hz): gyroscope 0.02 / 5.48 = 3.65e-3 rad/s/sqrt(Hz), accelerometer
#   0.098 / 5.48 = 1.79e-2 m/s^2/sqrt(Hz). No bias figure is published: random walks 1e-4 m/s^3/sqrt(Hz)
#   and 1e-5 rad/s^2/sqrt(Hz), residual biases 0.1 m/s^2 and 0.5 deg/s (consumer AHRS).
#   Imu.orientation (covariance 1.2e-3 rad^2) is the IMU's own magnetometer-aided attitude: the
#   importer passes it as the attitude stream.
# - GNSS: /fix covariance (about 0.81/0.81/3.24 m^2, type approximated) gives the sigmas; the
#   antenna position is not published (frame /gps has no transform): zero lever arm. No velocity.
# - A Husky is a ground vehicle: its GNSS course is its heading (when it drives forward), and a
#   skid-steer one: its centre (base_link) moves neither sideways nor up (non-holonomic constraint,
#   on for vehicle: ground). base_link is 0.3 m left of and 0.52 m below the IMU (the transform
#   above: imu_link at (0, -0.3, 0.52) in base_link), so the constraint's point is (0, 0.3, -0.52)
#   from the IMU in body FLU.
schema_version: 1
origin: null
vehicle: ground
imu:
  mounting_rpy_deg: [90, 0, -90]
  earth_rotation: true
  time_offset_s: 0.0
  accelerometer_noise_density: 1.79e-2
  accelerometer_random_walk: 1.0e-4
  gyroscope_noise_density: 3.65e-3
  gyroscope_random_walk: 1.0e-5
  accelerometer: {misalignment: [0, 0, 0], scale: [1, 1, 1], bias_m_s2: [0, 0, 0], residual_bias_sigma_m_s2: 0.1}
  gyroscope: {misalignment: [0, 0, 0], scale: [1, 1, 1], bias_deg_s: [0, 0, 0], residual_bias_sigma_deg_h: 1800.0}
gnss:
  lever_arm_m: [0.0, 0.0, 0.0]
  sigma_pos_m: [0.9, 0.9, 1.8]
  sigma_vel_m_s: [0.1, 0.1, 0.1]
  use_velocity: true
  time_offset_s: 0.0
  robust: {loss: huber, threshold: 3.0}
nonholonomic:
  lever_arm_m: [0.0, 0.3, -0.52]
stations: []
calibration: {}
