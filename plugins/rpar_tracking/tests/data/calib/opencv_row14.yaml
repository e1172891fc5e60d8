%YAML:1.0
---
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 600.5, 0., 320.25, 0., 601.5, 240.75, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 14
   dt: d
   data: [ 0.1, -0.2, 0.001, 0.002, 0.03, 0.004, 0.005, 0.006, 0.0007, 0.0008, 0.0009, 0.001, 0.0011, 0.0012 ]
