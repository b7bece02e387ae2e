# Snakemake profile for Kubernetes: every job is a pod (`pacerplus run LOG --out RUN --profile kubernetes`).
# Needs: `pip install snakemake-executor-plugin-kubernetes snakemake-storage-plugin-fs` (the `cluster`
# extra), a kubeconfig, a container image with this project installed (same path for the venv), and a
# ReadWriteMany PersistentVolumeClaim mounted in every pod at the path holding LOG and RUN: the stage
# commands read and write LOG and RUN by absolute path. Untested here (no cluster); adapt names below.
executor: kubernetes
jobs: 50
latency-wait: 30
container-image: "CHANGE_ME/pacerplus:0.1.0"
kubernetes-namespace: "default"
kubernetes-persistent-volumes:
  - "pacerplus-data:/data"    # <claim name>:<mount path>; put LOG and RUN under /data
default-storage-provider: fs  # the shared volume is the storage
default-storage-prefix: "/data"
shared-fs-usage:
  - persistence
  - software-deployment
  - sources
  - source-cache
# Memory per job: the stage declarations' mem_mb (STAGE in pacerplus/stages/<stage>/__init__.py).
default-resources:
  disk_mb: 2000
set-threads:
  keypoints: 2
  pose3d: 2
  simulate: 4
