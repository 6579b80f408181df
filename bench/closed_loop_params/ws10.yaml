# A closed-loop variant for bench/closed_loop.sh (the rest at the defaults): c_A = c_sem
# (the roughness layer left out of the appearance sum).
regolith_node:
  ros__parameters:
    weights:
      semantic: 1.0
