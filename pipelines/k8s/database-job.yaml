# The sweep database as a Kubernetes Indexed Job: one shard per completion
# index. `ptverify sweep` reads its shard from JOB_COMPLETION_INDEX (set by
# Kubernetes for Indexed Jobs) and PTVERIFY_SHARD_COUNT, which must equal
# spec.completions (Kubernetes does not put the count in the environment).
#
#   kubectl apply -f pipelines/k8s/database-job.yaml
#   kubectl wait --for=condition=complete job/ptverify-database --timeout=1h
#
# The image is built from deploy/Containerfile (docs/cluster.md):
#   docker build -f deploy/Containerfile -t registry.example.com/ptverify:0.1.0 .
# It holds /usr/local/bin/ptverify and /opt/ptverify/{data,pipelines} and runs
# as uid 10001. Adapt the image name and the volume (a ReadWriteMany claim
# every pod mounts, holding out/; fsGroup makes it writable for uid 10001). A retried pod reruns only its own shard;
# shards already done are skipped, and the pod that finishes last writes
# runs.parquet.
apiVersion: batch/v1
kind: Job
metadata:
  name: ptverify-database
  labels:
    app: ptverify
spec:
  completionMode: Indexed
  completions: 8        # number of shards; keep PTVERIFY_SHARD_COUNT equal
  parallelism: 8        # pods running at once
  backoffLimitPerIndex: 2
  maxFailedIndexes: 0
  template:
    metadata:
      labels:
        app: ptverify
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      containers:
        - name: sweep
          image: registry.example.com/ptverify:0.1.0   # deploy/Containerfile
          workingDir: /opt/ptverify
          command: ["/usr/local/bin/ptverify"]
          args:
            - sweep
            - --pipeline
            - pipelines/thesis.toml
            - --out
            - /data/out/thesis/database
            - --jobs
            - "2"
          env:
            - name: PTVERIFY_SHARD_COUNT
              value: "8"   # = spec.completions
          resources:
            requests:
              cpu: "2"
              memory: 512Mi
            limits:
              memory: 1Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: out
              mountPath: /data/out
      volumes:
        - name: out
          persistentVolumeClaim:
            claimName: ptverify-out
