name: no_hover_point
hover:
  hold_s: 3
