# The nightly database + validation run (pipelines/nightly.sh: the thesis
# sweep database, then `ptverify validate pipelines/fleet_validation.toml`)
# as a Kubernetes CronJob, every night at 02:00 UTC, into the same volume as
# the Indexed Job (database-job.yaml). The image is built from
# deploy/Containerfile (docs/cluster.md). The stages skip what is up to date,
# so a night without a new image or changed data costs seconds.
#
#   kubectl apply -f pipelines/k8s/nightly-cronjob.yaml
#   kubectl create job --from=cronjob/ptverify-nightly ptverify-nightly-now   # run it once now
#   kubectl logs job/ptverify-nightly-now
apiVersion: batch/v1
kind: CronJob
metadata:
  name: ptverify-nightly
  labels:
    app: ptverify
spec:
  schedule: "0 2 * * *"
  timeZone: "Etc/UTC"
  concurrencyPolicy: Forbid      # a night still running blocks the next, as the folder locks would
  startingDeadlineSeconds: 3600
  successfulJobsHistoryLimit: 3
  failedJobsHistoryLimit: 3
  jobTemplate:
    spec:
      backoffLimit: 1
      activeDeadlineSeconds: 14400   # 4 h, as the scrontab entry's --time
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
            - name: nightly
              image: registry.example.com/ptverify:0.1.0   # deploy/Containerfile
              workingDir: /opt/ptverify
              command: ["/bin/sh", "pipelines/nightly.sh"]
              env:
                - name: PTVERIFY_BIN
                  value: /usr/local/bin/ptverify
                - name: PTVERIFY_OUT
                  value: /data/out/nightly
                - name: PTVERIFY_JOBS
                  value: "2"   # = the cpu request
              resources:
                requests:
                  cpu: "2"
                  memory: 1Gi
                limits:
                  memory: 2Gi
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
