# yaml-language-server: $schema=../../schema/graph.schema.json
# Paper Fig. 18a (section 5.4): localization against wind (Fig. 18b, rain: fig18_rain.yaml). The flights of
# fig17_localization at 50 m in mean winds of 0-3 m/s (Dryden turbulence on top), consumer
# GPS; same estimators and model; ten seeds per case, as Fig. 17.
name: fig18_conditions
extends: fig17_localization.yaml
repeats: 10
cases:
  vertical_wind_0: { flight.wind: { speed_mps: 0 } }
  vertical_wind_1: { flight.wind: { speed_mps: 1 } }
  vertical_wind_2: { flight.wind: { speed_mps: 2 } }
  vertical_wind_3: { flight.wind: { speed_mps: 3 } }
  spiral_wind_0: { flight.mission: spiral, flight.wind: { speed_mps: 0 } }
  spiral_wind_1: { flight.mission: spiral, flight.wind: { speed_mps: 1 } }
  spiral_wind_2: { flight.mission: spiral, flight.wind: { speed_mps: 2 } }
  spiral_wind_3: { flight.mission: spiral, flight.wind: { speed_mps: 3 } }
