# A single NATS server with JetStream for Kiln's farm queue: a StatefulSet with one pod, its
# JetStream store on a PersistentVolumeClaim, and a headless Service `nats` (clients use
# nats://nats:4222; one replica, so the name resolves to that pod).
#
# This is enough for one farm and keeps `kubectl apply -k` self-contained. For production use
# the official Helm chart (nats-io/nats), which adds lame-duck shutdown, a config reloader,
# clustering, TLS and accounts. Its release named `nats` serves the same `nats:4222`, so the
# daemon and workers need no change; drop `nats.yaml` from kustomization.yaml and run:
#
#     helm repo add nats https://nats-io.github.io/k8s/helm/charts/
#     helm install nats nats/nats \
#       --set config.jetstream.enabled=true \
#       --set config.jetstream.fileStore.pvc.size=10Gi
#
# (add `--set config.cluster.enabled=true --set config.cluster.replicas=3` for a cluster; note
# that Kiln creates its stream and KV bucket with one replica, so raise their replicas with the
# `nats` CLI for them to survive the loss of a server).
#
# What Kiln keeps in JetStream is small: the work-queue stream KILN_JOBS holds only jobs not
# yet acked (a few hundred bytes each; the blobs live in the daemon's CAS), and the KV bucket
# kiln-results one completion per job key for 7 days. 2 GiB is ample for a farm.
---
apiVersion: v1
kind: Service
metadata:
  name: nats
  labels:
    app.kubernetes.io/name: nats
    app.kubernetes.io/component: queue
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: nats
    app.kubernetes.io/component: queue
  ports:
    - name: client
      port: 4222
      targetPort: client
    - name: monitor
      port: 8222
      targetPort: monitor
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: nats
  labels:
    app.kubernetes.io/name: nats
    app.kubernetes.io/component: queue
spec:
  serviceName: nats
  # One server. JetStream in a cluster needs 3 or more with routes between them: use the
  # chart (above) for that rather than raising this.
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: nats
      app.kubernetes.io/component: queue
  template:
    metadata:
      labels:
        app.kubernetes.io/name: nats
        app.kubernetes.io/component: queue
    spec:
      securityContext:
        # nats-server needs no root; fsGroup makes the store volume writable by it.
        runAsNonRoot: true
        runAsUser: 1000
        runAsGroup: 1000
        fsGroup: 1000
        seccompProfile:
          type: RuntimeDefault
      # On SIGTERM the server closes its connections and shuts JetStream down cleanly. The
      # daemon and workers reconnect by themselves; a job whose ack was lost is redelivered
      # after ack_wait.
      terminationGracePeriodSeconds: 60
      containers:
        - name: nats
          # 2.10 or newer (the KV API the farm uses).
          image: nats:2.11-alpine
          command: ["nats-server"]
          args:
            - -js                        # JetStream
            - -sd=/data                  # its store, on the PVC below
            - -m=8222                    # monitoring port: the probes below
            - --server_name=$(POD_NAME)  # a stable name across restarts (nats-0)
          env:
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
          ports:
            - name: client
              containerPort: 4222
            - name: monitor
              containerPort: 8222
          # JetStream recovers its store before it is healthy; give a large store time.
          startupProbe:
            httpGet:
              path: /healthz
              port: monitor
            periodSeconds: 5
            failureThreshold: 60
          # Ready (in the Service) once the server answers with JetStream enabled.
          readinessProbe:
            httpGet:
              path: /healthz?js-enabled-only=true
              port: monitor
            periodSeconds: 10
            timeoutSeconds: 5
          livenessProbe:
            httpGet:
              path: /healthz?js-enabled-only=true
              port: monitor
            periodSeconds: 30
            timeoutSeconds: 5
            failureThreshold: 3
          resources:
            requests:
              cpu: 100m
              memory: 128Mi
            limits:
              memory: 1Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /data
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: ["ReadWriteOnce"]
        # storageClassName: fast-ssd   # block storage; NFS is not recommended for JetStream
        resources:
          requests:
            storage: 2Gi
