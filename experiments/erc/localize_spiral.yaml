# yaml-language-server: $schema=../../schema/graph.schema.json
# Localization on one simulated 3-loop square-spiral flight at 30 m (see localize_vertical).
name: localize_spiral
extends: localize_vertical.yaml
set: { flight.mission: spiral }
