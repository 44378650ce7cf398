# Merge the shards of crosswalk-grid (apply after it completed; see grid-job.yaml).
apiVersion: batch/v1
kind: Job
metadata:
  name: crosswalk-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.org/crosswalk:latest
          command: ["crosswalk", "merge", "/results/grid", "--out-dir", "/results/grid/merged"]
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: crosswalk-results
