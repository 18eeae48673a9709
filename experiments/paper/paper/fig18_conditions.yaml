# Paper profile of Fig. 18: 100 flights per wind case (see fig17_localization.yaml).
extends: ../fig18_conditions.yaml
repeats: 100
set: { ekf.model_file: ../../../models/delivery_hex/lstm.json, ekf_takeoff.model_file: ../../../models/delivery_hex/lstm.json, lstm.model_file: ../../../models/delivery_hex/lstm.json }
