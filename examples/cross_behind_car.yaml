# A virtual pedestrian crosses the street just behind the car parked at x = 17.3 m (seen from the ego),
# stepping down the right curb, looking around from 1 s to 6 s.
#   pacerplus animate examples/cross_behind_car.yaml --out out/cross  (docs/animate.md)
scene:
  preset: {name: demo, seed: 0}
camera: {azimuth: 0, elevation: -10, distance: 12, lookat: [19, -3, 0.9]}   # a fixed view from the ego's side
pedestrians:
  - id: crosser
    path: [[20.5, -7.5], [20.5, 2.0]]
    speed: 1.3
    duration: 8
    content:
      - {motion: look_around, parts: head, start: 1, duration: 5, blend: 0.5}
