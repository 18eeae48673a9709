# Quick profile of Fig. 14 (CI smoke test): one speed, one trial per case, 0.3 s.
extends: ../fig14_overall.yaml
repeats: 1
set: { cam.duration_s: 0.3, eeppr.read_us: 250000 }
sweep:
  cam.rpm: [3000]
