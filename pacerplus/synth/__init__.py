"""Synthetic driving logs in the Waymo v2 layout, with full-body ground truth.

`generate.generate_preset(name, seed, out_dir)` builds each scenario of a preset (presets.py):
a MuJoCo street scene (terrain.py, props.py, pedestrians.py), an ego drive (ego.py), camera
renders (render.py), a top LiDAR (lidar.py), Waymo-style labels (labels.py), and writes the log
plus ground truth (writer.py).
"""
