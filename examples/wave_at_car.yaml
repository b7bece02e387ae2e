# A new pedestrian walks down the road lane towards the ego car and waves at it with the right hand
# from 2 s to 5 s (blending in and out over 0.4 s); the rest of the body walks as generated.
#   pacerplus animate examples/wave_at_car.yaml --out out/wave        (docs/animate.md)
scene:
  preset: {name: demo, seed: 0}   # the demo street: curbs, sidewalks, parked cars
camera: {azimuth: 0, elevation: -8, distance: 8}   # looking along +x: from the ego's side
pedestrians:
  - id: waver
    path: [[30, -2.5], [20, -2.5]]
    speed: 1.2
    duration: 8
    content:
      - {motion: wave_right, parts: right_arm, start: 2, duration: 3, blend: 0.4}
