# Quick profile of Fig. 18b (CI smoke test): 10 s of the flight, no rain and severe rain, the
# quick model.
extends: ../fig18_rain.yaml
set: { cam.duration_s: 10, ekf.model_file: ../../../models/delivery_hex_quick/lstm.json, lstm.model_file: ../../../models/delivery_hex_quick/lstm.json }
cases:
  rain_none: {}
  rain_severe: { cam.rain: severe }
