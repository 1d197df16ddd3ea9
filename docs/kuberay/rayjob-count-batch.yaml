# KubeRay RayJob: count one season's manifest on a Ray cluster that exists only for the job.
# `kubectl apply -f rayjob-count-batch.yaml`; KubeRay creates the RayCluster, runs the entrypoint
# on the head with RAY_ADDRESS set (so `--engine ray` attaches to this cluster) and deletes the
# cluster when the job ends. The image is the project's (ray 2.60, torch, `pip install .[vision,scale]`);
# the manifest, photos and weights are on the `survey-data` volume; the results database is
# written by the driver on the head, so it goes on that volume too.
apiVersion: ray.io/v1
kind: RayJob
metadata:
  name: count-batch-2026-season
spec:
  entrypoint: >-
    survey count-batch /data/season-2026/manifest.parquet
    --weights /data/models/wheat-heads.pt --engine ray
    --workers 4 --threads 1 --gpus-per-worker 1 --device cuda --batch-size 64
    --db /data/season-2026/counts.sqlite --parquet /data/season-2026/counts
    --kernels-per-head 40 --kernel-weight-g 0.04 --json --no-progress
  shutdownAfterJobFinishes: true
  ttlSecondsAfterFinished: 600
  runtimeEnvYAML: |
    env_vars:
      RAY_USAGE_STATS_ENABLED: "0"
      YOLO_OFFLINE: "1"
  rayClusterSpec:
    rayVersion: "2.60.0"  # the Ray in the image
    headGroupSpec:
      rayStartParams:
        num-cpus: "0"  # the head runs the driver and the database writer, no tasks
      template:
        spec:
          containers:
            - name: ray-head
              image: registry.example.org/wheatcopter:latest
              resources:
                limits: {cpu: "2", memory: 8Gi}
                requests: {cpu: "2", memory: 8Gi}
              volumeMounts:
                - {name: survey-data, mountPath: /data}
          volumes:
            - name: survey-data
              persistentVolumeClaim: {claimName: survey-data}
    workerGroupSpecs:
      - groupName: gpu
        replicas: 4
        minReplicas: 0
        maxReplicas: 8
        rayStartParams: {}
        template:
          spec:
            containers:
              - name: ray-worker
                image: registry.example.org/wheatcopter:latest
                lifecycle:
                  preStop:
                    exec: {command: ["/bin/sh", "-c", "ray stop"]}
                resources:
                  limits: {cpu: "8", memory: 32Gi, nvidia.com/gpu: "1"}
                  requests: {cpu: "8", memory: 32Gi, nvidia.com/gpu: "1"}
                volumeMounts:
                  - {name: survey-data, mountPath: /data}
                  - {name: dshm, mountPath: /dev/shm}  # Ray's object store lives here
            volumes:
              - name: survey-data
                persistentVolumeClaim: {claimName: survey-data}
              - name: dshm
                emptyDir: {medium: Memory, sizeLimit: 10Gi}
