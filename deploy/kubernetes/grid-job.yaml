# A crosswalk grid as a Kubernetes Indexed Job: `completions` shards, each pod runs
# shard $JOB_COMPLETION_INDEX of CROSSWALK_SHARDS (keep the two equal) into
# /results/grid/shard-III-of-NNN on a shared volume; the merge Job below runs once all
# of them completed:
#
#   kubectl apply -f grid-job.yaml            # the shards
#   kubectl wait --for=condition=complete job/crosswalk-grid --timeout=24h
#   kubectl apply -f merge-job.yaml           # results in /results/grid/merged
#
# A failed shard is retried by the Job itself (backoffLimitPerIndex, Kubernetes 1.29 or
# later; validated against the 1.33 schema); a shard that finished is never rerun. The image needs the crosswalk binary, its data folder
# (CROSSWALK_HOME: scenarios/, prompts/, net/, memory_store/) and SUMO (Debian's `sumo`);
# for the libsumo backend, the shim libcrosswalk_libsumo.so beside the binary (README "SUMO backends").
# The model servers run as their own Deployment + Service (llama.cpp server, vLLM or
# Ollama); list several replicas' addresses in --llm to pool them.
apiVersion: batch/v1
kind: Job
metadata:
  name: crosswalk-grid
spec:
  completionMode: Indexed
  completions: 10
  parallelism: 10
  backoffLimitPerIndex: 2
  maxFailedIndexes: 3
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: registry.example.org/crosswalk:latest
          command: ["crosswalk", "batch"]
          args:
            - --out-dir=/results/grid
            - --scenario=single-crossing,three-pedestrians,turn-back,hesitation,bidirectional
            - --seeds=50
            - --policy=expert,llm
            - --llm=openai:gemma3-1b@http://llm-0.llm:8080,http://llm-1.llm:8080
          env:
            - name: CROSSWALK_SHARDS
              value: "10"
            - name: CROSSWALK_HOME
              value: /opt/crosswalk
            # The shared response cache, read by every shard (each writes its own).
            - name: XDG_CACHE_HOME
              value: /results/cache
          resources:
            requests: { cpu: "1", memory: 1Gi }
            limits: { cpu: "1", memory: 2Gi }
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: crosswalk-results
