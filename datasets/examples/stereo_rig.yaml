# ajar rig file: a stereo pair (left = reference "camera" frame), a 2D laser and gravity.
# Each camera block has exactly the ROS camera_info keys. Transforms are 4x4 row-major.
left:
  image_width: 640
  image_height: 480
  camera_name: left
  camera_matrix: {rows: 3, cols: 3, data: [525, 0, 319.5, 0, 525, 239.5, 0, 0, 1]}
  distortion_model: plumb_bob
  distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}
  rectification_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}
  projection_matrix: {rows: 3, cols: 4, data: [525, 0, 319.5, 0, 0, 525, 239.5, 0, 0, 0, 1, 0]}
right:
  image_width: 640
  image_height: 480
  camera_name: right
  camera_matrix: {rows: 3, cols: 3, data: [525, 0, 319.5, 0, 525, 239.5, 0, 0, 1]}
  distortion_model: plumb_bob
  distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}
  rectification_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}
  projection_matrix: {rows: 3, cols: 4, data: [525, 0, 319.5, -47.25, 0, 525, 239.5, 0, 0, 0, 1, 0]}
# p_in_right = right_from_left * p_in_left: the right camera sits 9 cm to the right (+x).
right_from_left: {rows: 4, cols: 4, data: [1, 0, 0, -0.09, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}
# p_in_laser = laser_from_camera * p_in_camera. Laser axes: x forward, y left, z up; here the
# laser sits 1.0 m below a level camera (camera at 1.3 m, laser at 0.3 m above the floor).
laser_from_camera: {rows: 4, cols: 4, data: [0, 0, 1, 0, -1, 0, 0, 0, 0, -1, 0, 1.0, 0, 0, 0, 1]}
camera_height_m: 1.3
gravity_in_camera: [0, 1, 0]
