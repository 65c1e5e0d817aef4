# ajar rig file (see README.md, 'Rig file')
left:
  image_width: 640
  image_height: 480
  camera_name: camera
  camera_matrix:
    rows: 3
    cols: 3
    data: [525, 0, 319.5, 0, 525, 239.5, 0, 0, 1]
  distortion_model: plumb_bob
  distortion_coefficients:
    rows: 1
    cols: 5
    data: [0, 0, 0, 0, 0]
  rectification_matrix:
    rows: 3
    cols: 3
    data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
  projection_matrix:
    rows: 3
    cols: 4
    data: [525, 0, 319.5, 0, 0, 525, 239.5, 0, 0, 0, 1, 0]
right:
  image_width: 640
  image_height: 480
  camera_name: right
  camera_matrix:
    rows: 3
    cols: 3
    data: [525, 0, 319.5, 0, 525, 239.5, 0, 0, 1]
  distortion_model: plumb_bob
  distortion_coefficients:
    rows: 1
    cols: 5
    data: [0, 0, 0, 0, 0]
  rectification_matrix:
    rows: 3
    cols: 3
    data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
  projection_matrix:
    rows: 3
    cols: 4
    data: [525, 0, 319.5, -47.25, 0, 525, 239.5, 0, 0, 0, 1, 0]
right_from_left:
  rows: 4
  cols: 4
  data: [1, 0, 0, -0.089999999999999997, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
laser_from_camera:
  rows: 4
  cols: 4
  data: [0, 0, 1, -0.10000000000000001, -1, 0, 0, 0, 0, -1, 0, 0.76087145366412234, 0, 0, 0, 1]
camera_height_m: 1.0608714536641224
gravity_in_camera: [0, 1, 0]
