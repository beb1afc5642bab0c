# The scene's own plane floor: no terrain is added (the default).
name: flat
kind: flat
