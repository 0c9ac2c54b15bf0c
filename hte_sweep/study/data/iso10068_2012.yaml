# Hand-arm models of ISO 10068:2012, as used in the energy-flow study of
# human-tool systems (docs/physics.md, section 1). One independent chain per
# direction. Points are numbered from 1; an element joins two points, or a
# point and "ground". The tool (a rigid mass given per case) is added to
# `tool_point`; the force F0 sin(2 pi f t) acts on `force_point`.
# A point's `mass` may be a list: its masses move together and are summed.
# `label` names a model in figures and reports (default: its `description`).
models:
  iso10068_2012_model1:
    label: ISO 10068:2012 model 1
    description: ISO 10068:2012 model with two points of reduction
    directions:
      x:
        points: [{mass: 0.5479}, {mass: 0.0391}]
        elements:
          - {between: [ground, 1], k: 400, c: 22.5}
          - {between: [1, 2], k: 0, c: 202.6}
        tool_point: 2
        force_point: 2
      y:
        points: [{mass: 0.5374}, {mass: 0.0100}]
        elements:
          - {between: [ground, 1], k: 400, c: 38.3}
          - {between: [1, 2], k: 17648, c: 75.5}
        tool_point: 2
        force_point: 2
      z:
        points: [{mass: 1.2458}, {mass: 0.0742}]
        elements:
          - {between: [ground, 1], k: 1000, c: 108.1}
          - {between: [1, 2], k: 50000, c: 142.4}
        tool_point: 2
        force_point: 2
  iso10068_2012_model2:
    label: ISO 10068:2012 model 2
    description: ISO 10068:2012 model with three points of reduction (m3 and m4 move together)
    directions:
      x:
        points: [{mass: 0.4129}, {mass: 0.0736}, {mass: [0.0163, 0.0100]}]
        elements:
          - {between: [ground, 1], k: 400, c: 20.0}
          - {between: [1, 2], k: 200, c: 100}
          - {between: [1, 3], k: 4000, c: 144.6}
          - {between: [2, 3], k: 8000, c: 79.9}
        tool_point: 3
        force_point: 3
      y:
        points: [{mass: 0.7600}, {mass: 0.0521}, {mass: [0.0060, 0.0028]}]
        elements:
          - {between: [ground, 1], k: 500, c: 28.1}
          - {between: [1, 2], k: 100, c: 39.7}
          - {between: [1, 3], k: 4907, c: 50.7}
          - {between: [2, 3], k: 17943, c: 14.3}
        tool_point: 3
        force_point: 3
      z:
        points: [{mass: 1.1252}, {mass: 0.0769}, {mass: [0.0200, 0.0100]}]
        elements:
          - {between: [ground, 1], k: 1000, c: 111.5}
          - {between: [1, 2], k: 12000, c: 39.3}
          - {between: [1, 3], k: 43635, c: 86.8}
          - {between: [2, 3], k: 174542, c: 121.0}
        tool_point: 3
        force_point: 3
