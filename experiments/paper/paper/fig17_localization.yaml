# Paper profile of Fig. 17: 100 flights per case. The paper states no N for its localization
# runs ("repeated experiments ... averaged"); we take the N = 100 of its speed evaluation.
# Model paths are relative to this file, one level deeper than the base's.
extends: ../fig17_localization.yaml
repeats: 100
set: { ekf.model_file: ../../../models/delivery_hex/lstm.json, ekf_takeoff.model_file: ../../../models/delivery_hex/lstm.json, lstm.model_file: ../../../models/delivery_hex/lstm.json }
