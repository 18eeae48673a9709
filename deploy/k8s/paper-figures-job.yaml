# Step 2: the paper's evaluation as an Indexed Job. Pod I (JOB_COMPLETION_INDEX) runs shard
# I of N of `eventpro paper-figures` into /data/out/shard-I-of-N. SHARDS must equal
# `completions`; change both together.
apiVersion: batch/v1
kind: Job
metadata:
  name: eventpro-paper-figures
  labels: { app: eventpro }
spec:
  completionMode: Indexed
  completions: 20
  parallelism: 20
  # A failed shard is retried on its own; its trials stay listed as missing if it never succeeds.
  backoffLimitPerIndex: 2
  maxFailedIndexes: 20
  template:
    metadata:
      labels: { app: eventpro }
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: eventpro:latest
          command: ["eventpro-shard"]
          env:
            - { name: SHARDS, value: "20" }
            - { name: PROFILE, value: paper }
            - { name: EXPERIMENTS, value: /data/experiments/paper }
            - { name: OUT, value: /data/out }
          resources:
            requests: { cpu: "2", memory: 4Gi }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: eventpro-data }
