image: s102_bedroom_corner.pgm
mode: trinary
resolution: 0.05000000074505806
origin: [-2.05, -2.15, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
