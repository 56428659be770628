# A hilbench sweep as a Kubernetes Indexed Job: one shard per completion index, results
# to a volume every pod shares (ReadWriteMany), then a merge Job:
#
#   kubectl apply -f examples/cluster/sweep-job.yaml
#   kubectl wait --for=condition=complete --timeout=2h job/hilbench-sweep
#   kubectl apply -f examples/cluster/merge-job.yaml
#
# hilbench takes its shard from JOB_COMPLETION_INDEX, which the Job controller sets in
# every pod of an Indexed Job; --shards must equal `completions`. The image is the
# repository's (examples/cluster/Dockerfile).
apiVersion: batch/v1
kind: Job
metadata:
  name: hilbench-sweep
spec:
  completionMode: Indexed
  completions: 10
  parallelism: 10
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: hilbench:latest
          resources:
            requests: {cpu: "2", memory: 512Mi}
          env:
            - name: SHARDS
              value: "10"
            - name: SWEEP_ARGS
              value: "--arm paper --controllers all --delay 0ms..10ms:0.5ms --jitter 0,0.5ms,1ms --loss 0,1% --seeds 20"
          command: ["sh", "-c"]
          args:
            - exec hilbench sweep $SWEEP_ARGS --engine in-process --shards "$SHARDS" --out "/results/shard-$JOB_COMPLETION_INDEX"
          volumeMounts:
            - {name: results, mountPath: /results}
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: hilbench-results
