# Scenario I (SPEC): straight discontinuity, silicone where y < 30, wood elsewhere.
name: I
shape: [30, 60, 1]
task: [M8, M10]        # a = silicone (Ω → 1), b = wood (Ω → 0)
start: [28, 30, 0]
background: M10
regions:
  - material: M8
    halfspace: {axis: y, below: 30}
