# A closed-loop variant for bench/closed_loop.sh (the rest at the defaults): a cell only one
# source saw takes that source's cost (UnknownPolicy::UseKnown) instead of staying unknown.
regolith_node:
  ros__parameters:
    one_sided: use_known
