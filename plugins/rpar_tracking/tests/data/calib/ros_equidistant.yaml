image_width: 640
image_height: 480
camera_name: fisheye
camera_matrix:
  rows: 3
  cols: 3
  data: [300, 0, 320, 0, 300, 240, 0, 0, 1]
distortion_model: equidistant
distortion_coefficients:
  rows: 1
  cols: 4
  data: [0.1, 0.01, 0.001, 0.0001]
