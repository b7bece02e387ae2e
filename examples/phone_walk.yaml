# The demo scene's ped_legs (walking along the right road edge) takes a phone call with the right hand
# from 1 s to 6 s: its reconstructed motion elsewhere, the phone pose on the right arm.
#   pacerplus animate examples/phone_walk.yaml --out out/phone        (docs/animate.md)
scene:
  preset: {name: demo, seed: 0}
camera: {azimuth: 120, elevation: -12, distance: 5}
pedestrians:
  - from: ped_legs
    id: ped_legs_phone
    content:
      - {motion: phone_call_right, parts: right_arm, start: 1, duration: 5, blend: 0.5}
