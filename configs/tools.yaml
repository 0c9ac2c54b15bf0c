# Tools compared by waveform: a pure sine, a rotating tool (the rotation rate
# and two harmonics) and a percussive one (short blows: ten harmonics, from
# percussive.csv), over ISO 10068:2012's 10-500 Hz range in 1/3-octave bands,
# both models, x, y and z, three tool masses; 10 s from rest each:
# 2 x 3 x 3 x 18 x 1 x 3 = 972 cases.
models: [iso10068_2012_model1, iso10068_2012_model2]
directions: [x, y, z]
forcing:
  sine:
    components: [{ratio: 1}]
  rotary:
    components:
      - {ratio: 1}
      - {ratio: 2, amplitude: 0.5, phase: 90}
      - {ratio: 3, amplitude: 0.25, phase: 45}
  percussive:
    file: percussive.csv
frequency: {third_octave: [10, 500]}   # Hz: the fundamental
amplitude: 100                         # N
tool_mass: [2, 5, 8]                   # kg
duration: 10                           # s
integrator: rk4
dt: auto
