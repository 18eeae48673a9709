# Ablation (paper 4.2): what the command inference costs the fusion. The vertical flight at
# 50 m (experiments/erc/localize_vertical.yaml), 20 seeds, with both EKFs given the flight
# plan's commands (sim.flight's motions, each known from its segment's start: what a ground
# station that sent them knows) instead of classify.commands' predictions.
extends: ../erc/localize_vertical.yaml
name: ablation_localize_plan_commands
set: { flight.altitude_m: 50, measured.distance_m: 50 }
repeats: 20
nodes:
  - id: ekf
    inputs: { speeds: measured.estimates, gps: flight.gps, commands: flight.motions }
  - id: ekf_takeoff
    inputs: { speeds: measured.estimates, gps: flight.gps, commands: flight.motions }
