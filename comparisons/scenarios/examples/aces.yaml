image: aces.png
resolution: 0.05
origin:
- -27.377804386265062
- -48.58054057131845
- 0.0
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
