# Rig of ../shared/data/rtklibexplorer_GNSS_IMU/walk_0827 (SOURCES.md section 6), from the author's
# published configuration only:
# - IMU orientation rpy (180, 0, -90) deg in FRD, no misalignment given: in the body FLU frame
#   roll 0, pitch 0, yaw +90 deg (the drive's conversion: FRD yaw y -> FLU yaw -y).
# - No lever arms are published for the walk: zero.
# - No time offset ("no time offset").
# - Noise densities: those published for the drive's IMU (the same logger): gyroscope
#   0.0038 deg/s/sqrt(Hz) = 6.63e-5 rad/s/sqrt(Hz), accelerometer 70 ug/sqrt(Hz) = 6.86e-4
#   m/s^2/sqrt(Hz); random walks and residual biases as in the drive's rig (MEMS order).
# - GNSS sigmas: the .pos file's sdn/sde/sdu and sdvn/sdve/sdvu.
# - Handheld: the device's heading is not the walking direction, so the course is no heading
#   (the multirotor rule).
schema_version: 1
origin: null
vehicle: multirotor
imu:
  mounting_rpy_deg: [0, 0, 90]
  earth_rotation: true
  time_offset_s: 0.0
  accelerometer_noise_density: 6.86e-4
  accelerometer_random_walk: 1.0e-4
  gyroscope_noise_density: 6.63e-5
  gyroscope_random_walk: 1.0e-5
  accelerometer: {misalignment: [0, 0, 0], scale: [1, 1, 1], bias_m_s2: [0, 0, 0], residual_bias_sigma_m_s2: 0.05}
  gyroscope: {misalignment: [0, 0, 0], scale: [1, 1, 1], bias_deg_s: [0, 0, 0], residual_bias_sigma_deg_h: 720.0}
gnss:
  lever_arm_m: [0.0, 0.0, 0.0]
  sigma_pos_m: [0.02, 0.02, 0.04]
  sigma_vel_m_s: [0.05, 0.05, 0.05]
  use_velocity: true
  time_offset_s: 0.0
  robust: {loss: huber, threshold: 3.0}
stations: []
calibration: {}
