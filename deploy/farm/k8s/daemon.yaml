# The Kiln daemon of the farm: watches the project, plans each level's job graph and publishes
# its ready jobs to NATS (`kiln serve --farm`), and serves the CAS the workers fetch inputs
# from and upload outputs to (`/v1/cas/{digest}`), the dashboard, the HTTP API and
# `/metrics`. One replica: the daemon takes an exclusive lock on PROJECT/.kiln/daemon.lock, so
# a second one on the same project would stop at startup.
#
# A StatefulSet rather than a Deployment: it never starts a replacement pod before the old
# one is gone (not even when a node stops answering), which the lock and the ReadWriteOnce
# volumes want, and it keeps its cache claim (kiln-cache-kiln-0) across restarts.
---
# The project: the levels (.gltf/.glb with their buffers, textures and .kiln.toml sidecars).
# The daemon writes PROJECT/.kiln/ (its lock and the published-manifest pointers), so it is
# mounted read-write. Fill it with e.g.
#     kubectl cp demo kiln-0:/project/demo
# or replace this claim with one bound to the volume your editors or CI write to (a
# ReadWriteMany share; the watcher then sees only the changes it is told about by that
# filesystem, so on NFS and the like a restart or a save through the daemon's node may be
# needed for a change to be noticed).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: kiln-project
  labels:
    app.kubernetes.io/name: kiln
    app.kubernetes.io/component: daemon
spec:
  accessModes: ["ReadWriteOnce"]
  resources:
    requests:
      storage: 10Gi
---
# Headless: `kiln` resolves to the daemon pod's address once it is ready, which is what the
# workers' --cas=http://kiln:7777 uses. To reach the dashboard from outside the cluster, add a
# Service of type LoadBalancer or an Ingress (and its host name to --allow-host below), or use
#     kubectl port-forward svc/kiln 7777:7777
apiVersion: v1
kind: Service
metadata:
  name: kiln
  labels:
    app.kubernetes.io/name: kiln
    app.kubernetes.io/component: daemon
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: kiln
    app.kubernetes.io/component: daemon
  ports:
    - name: http
      port: 7777
      targetPort: http
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: kiln
  labels:
    app.kubernetes.io/name: kiln
    app.kubernetes.io/component: daemon
spec:
  serviceName: kiln
  replicas: 1   # never more: see the top of this file
  selector:
    matchLabels:
      app.kubernetes.io/name: kiln
      app.kubernetes.io/component: daemon
  template:
    metadata:
      labels:
        app.kubernetes.io/name: kiln
        app.kubernetes.io/component: daemon
      annotations:
        # For a Prometheus that discovers pods by annotation: `GET /metrics` is open (reads
        # need no token).
        prometheus.io/scrape: "true"
        prometheus.io/port: "7777"
        prometheus.io/path: /metrics
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        # The volumes (project, cache, token) are group-owned by this gid and writable by it.
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      # SIGTERM: the daemon stops its server and watcher and cancels the bakes in progress;
      # the next start bakes those levels again, reusing every job already in the cache.
      terminationGracePeriodSeconds: 60
      containers:
        - name: kiln
          image: kiln
          args:
            - serve
            - /project
            # Every interface of the pod. A non-loopback address needs --token-file: PUT,
            # POST and DELETE need the bearer token; GET and HEAD (the CAS, the dashboard,
            # /healthz, /metrics) are open to whoever reaches the pod.
            - --addr=0.0.0.0:7777
            - --token-file=/etc/kiln/token/token
            - --cache=/var/cache/kiln
            # Evicts least-recently-used cache entries past this many bytes (never what a
            # published manifest uses). Keep it under the cache claim's size below, with room
            # for a bake's new blobs: 40 GiB of a 50 GiB claim.
            - --max-cache-bytes=42949672960
            - --threads=$(KILN_THREADS)
            # The names clients put in `Host`. The daemon answers only localhost, its bound
            # address (any IP literal when bound to 0.0.0.0, which covers the kubelet's probes
            # and port-forwards) and these, against DNS rebinding. Add your Ingress's host. (A
            # bare `--allow-host=*` would turn the check off.)
            - --allow-host=kiln
            - --allow-host=kiln.$(POD_NAMESPACE)
            - --allow-host=kiln.$(POD_NAMESPACE).svc
            - --allow-host=kiln.$(POD_NAMESPACE).svc.cluster.local
            - --farm=nats://nats:4222
            # Queue settings, the same as the workers' (see workers.yaml).
            - --ack-wait=30
            - --max-deliver=4
            # A NATS server with accounts (the chart with auth): mount the Secret below and
            #   - --nats-creds=/etc/kiln/nats/kiln.creds
            # Also run farm jobs inside the daemon on N workers (default none):
            #   - --local-workers=2
          env:
            # Threads for the jobs the daemon runs itself (planning, the front jobs of a
            # level): its CPU limit, rounded up, so the two cannot drift apart.
            - name: KILN_THREADS
              valueFrom:
                resourceFieldRef:
                  resource: limits.cpu
                  divisor: "1"
            - name: POD_NAMESPACE
              valueFrom:
                fieldRef:
                  fieldPath: metadata.namespace
          ports:
            - name: http
              containerPort: 7777
          # The kubelet sends `Host: <pod IP>:7777`, which the Host check allows (an IP
          # literal, the daemon being bound to 0.0.0.0). /healthz answers {"status":"ok",...}
          # once the HTTP server runs; it does not wait for bakes.
          #
          # Startup: opening the cache and loading the published manifests come first; allow
          # up to 5 minutes for a large cache before the other probes start.
          startupProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            failureThreshold: 30
          # Ready: in the `kiln` Service, so workers and bakes reach it.
          readinessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 3
          # Alive: restarted after a minute without an answer. Bakes run on their own threads,
          # so a long bake does not delay /healthz.
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 20
            timeoutSeconds: 5
            failureThreshold: 3
          resources:
            # Planning and the front jobs; the tiles run on the workers. A whole level baked in
            # one process peaks under 2 GB (crates/atlas/PACKING.md).
            requests:
              cpu: "2"
              memory: 2Gi
            limits:
              cpu: "4"
              memory: 8Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: project
              mountPath: /project
            - name: cache
              mountPath: /var/cache/kiln
            - name: token
              mountPath: /etc/kiln/token
              readOnly: true
            # - name: nats-creds
            #   mountPath: /etc/kiln/nats
            #   readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: project
          persistentVolumeClaim:
            claimName: kiln-project
        - name: token
          secret:
            secretName: kiln-token   # kustomization.yaml generates it; shape: secret.example.yaml
            defaultMode: 0440
        # - name: nats-creds
        #   secret:
        #     secretName: kiln-nats-creds
        #     defaultMode: 0440
        - name: tmp
          emptyDir:
            sizeLimit: 1Gi
  volumeClaimTemplates:
    # The CAS: every artifact of every level, and what the workers upload. Size it past
    # --max-cache-bytes (above).
    - metadata:
        name: cache
        labels:
          app.kubernetes.io/name: kiln
          app.kubernetes.io/component: daemon
      spec:
        accessModes: ["ReadWriteOnce"]
        # storageClassName: fast-ssd
        resources:
          requests:
            storage: 50Gi
