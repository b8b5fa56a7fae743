# The farm's workers: `kiln worker` pods that pull jobs from the NATS work queue (all of them
# share one durable consumer, kiln-workers, so each job goes to one worker), fetch the job's
# description and inputs from the daemon's CAS (BLAKE3-checked), run it, upload the outputs,
# record the completion in the kiln-results KV bucket and only then ack. Workers hold no state
# that matters: scale them freely (`kubectl scale deployment/kiln-worker --replicas=N`) or
# with an autoscaler on the queue's pending count.
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: kiln-worker
  labels:
    app.kubernetes.io/name: kiln
    app.kubernetes.io/component: worker
spec:
  # Workers x CPU limit = the farm's cores. A job runs on one worker, so more workers bake more
  # tiles at once; more threads per worker make each tile faster.
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: kiln
      app.kubernetes.io/component: worker
  strategy:
    type: RollingUpdate
    rollingUpdate:
      # A new worker must be ready (connected to NATS) before an old one is told to stop, so
      # a rollout never lowers the farm's capacity; it needs room for a quarter more pods.
      maxSurge: 25%
      maxUnavailable: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: kiln
        app.kubernetes.io/component: worker
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      # SIGTERM (a rollout, a scale-down, a node drain): the worker fetches no new job,
      # finishes the current one, uploads, reports and acks it, then exits 0. Give it the
      # length of the longest job at this CPU limit, with room for the upload. A tile of the
      # default 65,536 texels at final quality (256 to 1024 samples a texel) is 20 to 80
      # CPU-seconds on the example level (services/kiln/BENCH.md section 5) and more on heavy
      # scenes: up to a minute or so. A worker killed past this grace loses nothing but time:
      # its job is redelivered to another worker after --ack-wait.
      terminationGracePeriodSeconds: 180
      # Spread workers over nodes, so that one node's loss takes few of them.
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: kiln
              app.kubernetes.io/component: worker
      containers:
        - name: worker
          image: kiln
          args:
            - worker
            - --nats=nats://nats:4222
            # The daemon's CAS (daemon.yaml's headless Service). `Host: kiln:7777` is one of
            # the names the daemon allows.
            - --cas=http://kiln:7777
            # Threads per job = the CPU limit (below), through KILN_THREADS: more threads than
            # the limit only get throttled, fewer leave paid-for CPU idle.
            - --threads=$(KILN_THREADS)
            # The name in logs and in the completion records: the pod's.
            - --name=$(POD_NAME)
            # The daemon's bearer token, for PUTs of outputs to its CAS.
            - --token-file=/etc/kiln/token/token
            # The worker's own store of fetched inputs and produced outputs (the emptyDir
            # below: it survives a container restart, not the pod).
            - --cache=/var/cache/kiln
            # Written once the worker is connected to NATS and the consumer exists, removed
            # when it stops: what the readiness probe tests.
            - --ready-file=/run/kiln/ready
            # Queue settings, applied only by the process that creates the consumer first
            # (usually the daemon): give every farm process the same values, and see
            # deploy/README.md before changing them on a running farm.
            #   ack_wait: how long a delivered job may go without an ack or a heartbeat before
            #     NATS redelivers it. A live worker heartbeats every ack_wait/4 however long
            #     the job runs, so this bounds how long a dead worker holds a job.
            #   max_deliver: deliveries before a job fails for good (a failing job is tried
            #     up to this many times in all, on whichever workers fetch it).
            - --ack-wait=30
            - --max-deliver=4
            # A NATS server with accounts: mount the Secret below and
            #   - --nats-creds=/etc/kiln/nats/kiln.creds
          env:
            # The CPU limit, rounded up to whole cores.
            - name: KILN_THREADS
              valueFrom:
                resourceFieldRef:
                  resource: limits.cpu
                  divisor: "1"
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
          # No Service routes to workers (they listen on nothing); readiness is what
          # `kubectl rollout status`, the rollout above (maxUnavailable: 0) and the READY
          # column go by. The ready file exists from the moment the worker is connected and
          # its consumer exists until it stops. No liveness probe: the worker rides out a NATS
          # restart by itself (the client reconnects and the fetch loop retries), a CAS error
          # fails only that delivery, and a long job is not a hang.
          readinessProbe:
            exec:
              command: ["test", "-f", "/run/kiln/ready"]
            initialDelaySeconds: 2
            periodSeconds: 5
            failureThreshold: 3
          resources:
            # --threads should equal the CPU limit: it follows limits.cpu (KILN_THREADS above);
            # keep them equal if you ever set --threads by hand. CPU and memory requests equal
            # to the limits give Guaranteed QoS (last to be evicted; whole cores under the
            # kubelet's static CPU manager policy). Memory: a worker holds one job's scene
            # and tile; a whole level baked in one process peaks under 2 GB
            # (crates/atlas/PACKING.md), so 4 GiB leaves room.
            requests:
              cpu: "4"
              memory: 4Gi
              ephemeral-storage: 2Gi
            limits:
              cpu: "4"
              memory: 4Gi
              ephemeral-storage: 12Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: cache
              mountPath: /var/cache/kiln
            - name: run
              mountPath: /run/kiln
            - name: tmp
              mountPath: /tmp
            # - name: nats-creds
            #   mountPath: /etc/kiln/nats
            #   readOnly: true
            - name: token
              mountPath: /etc/kiln/token
              readOnly: true
      volumes:
        # Grows with the inputs of the jobs the worker ran (scenes, textures); past the
        # limit the pod is evicted and replaced with an empty one, and its job redelivered.
        - name: cache
          emptyDir:
            sizeLimit: 10Gi
        - name: run
          emptyDir:
            medium: Memory
            sizeLimit: 1Mi
        - name: tmp
          emptyDir:
            sizeLimit: 1Gi
        # - name: nats-creds
        #   secret:
        #     secretName: kiln-nats-creds
        #     defaultMode: 0440
        - name: token
          secret:
            secretName: kiln-token   # kustomization.yaml generates it; shape: secret.example.yaml
            defaultMode: 0440
