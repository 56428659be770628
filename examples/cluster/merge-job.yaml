# The merge of the shards that examples/cluster/sweep-job.yaml wrote (apply it once that
# Job is complete). It refuses (exit 2, naming which) a missing shard, a shard of another
# sweep or a shard given twice; add --partial to merge what is there.
apiVersion: batch/v1
kind: Job
metadata:
  name: hilbench-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: hilbench:latest
          command: ["sh", "-c"]
          args:
            - exec hilbench sweep merge /results/shard-* --out /results/merged
          volumeMounts:
            - {name: results, mountPath: /results}
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: hilbench-results
