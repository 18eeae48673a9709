# yaml-language-server: $schema=../../schema/graph.schema.json
# The measured-speed error of Count Every Rotation against distance on the simulated
# hexacopter (Fig. 15b's cases, every method of fig14_overall): the figures `speed.measured`
# takes its default relative error from (see its doc comment for the run they came from).
extends: ../paper/fig15_robustness.yaml
name: speed_error_by_distance
repeats: 2
cases:
  distance_10: { cam.distance_m: 10 }
  distance_20: { cam.distance_m: 20 }
  distance_30: { cam.distance_m: 30 }
  distance_40: { cam.distance_m: 40 }
  distance_50: { cam.distance_m: 50 }
  distance_60: { cam.distance_m: 60 }
