# The three kbs services from one image. The reasoner listens; sim and controller connect to it
# (Zenoh peer mode). The theories folder is mounted from the host, so editing a theory file
# hot-swaps it in the running reasoner. For several machines, start the optional router
# (`docker-compose --profile router up`) and point KBS_CONNECT of every service at it.
#
#   docker-compose up                       # pour with the PR2, lockstep
#   TASK=drain docker-compose up            # another task
#
# The secure profile (TLS with mutual authentication and access control by certificate, see
# protocol/README.md) runs the same three services under other names, with certificates from a
# one-shot `certs` service written to ./certs (kept and reused on later runs). Name the services,
# so the open ones above do not start too:
#
#   docker-compose --profile secure up certs reasoner-secure sim-secure controller-secure
#   kbs theories --secure certs --connect tls/127.0.0.1:7443   # from the host, as the viewer
version: "3.8"

x-kbs: &kbs
  build: .
  image: kbs:latest
  restart: "no"
  stop_signal: SIGTERM
  stop_grace_period: 5s

services:
  reasoner:
    <<: *kbs
    command: ["reasoner", "--theories", "/theories", "--listen", "tcp/0.0.0.0:7447"]
    environment:
      KBS_CONNECT: "${KBS_ROUTER:-}"
    volumes:
      - ./theories:/theories
    ports:
      - "7447:7447"

  sim:
    <<: *kbs
    command: ["sim", "--scene", "${TASK:-pour}", "--robot", "${ROBOT:-pr2}", "--seed", "${SEED:-0}", "--lockstep"]
    environment:
      KBS_CONNECT: "${KBS_CONNECT:-tcp/reasoner:7447}"
      KBS_LISTEN: "tcp/0.0.0.0:0"   # so Zenoh gossip can link sim and controller directly
    depends_on:
      - reasoner

  controller:
    <<: *kbs
    command: ["controller", "--task", "${TASK:-pour}", "--robot", "${ROBOT:-pr2}", "--lockstep"]
    environment:
      KBS_CONNECT: "${KBS_CONNECT:-tcp/reasoner:7447}"
      KBS_LISTEN: "tcp/0.0.0.0:0"   # so Zenoh gossip can link sim and controller directly
    depends_on:
      - reasoner
      - sim

  zenohd:
    image: eclipse/zenoh:latest
    profiles: ["router"]
    command: ["--listen", "tcp/0.0.0.0:7448", "--rest-http-port", "8000"]
    ports:
      - "7448:7448"
      - "8000:8000"

  # -- the secure profile ----------------------------------------------------------------------
  certs:
    <<: *kbs
    profiles: ["secure"]
    # each service's certificate also names the host the others reach it by
    command: ["certs", "/certs", "--host", "reasoner=reasoner-secure", "--host", "sim=sim-secure",
              "--host", "controller=controller-secure"]
    volumes:
      - ./certs:/certs

  reasoner-secure:
    <<: *kbs
    profiles: ["secure"]
    command: ["reasoner", "--theories", "/theories", "--secure", "/certs",
              "--listen", "tls/0.0.0.0:7447"]
    volumes:
      - ./theories:/theories
      - ./certs:/certs:ro
    ports:
      - "${KBS_SECURE_PORT:-7443}:7447"
    depends_on:
      certs:
        condition: service_completed_successfully

  sim-secure:
    <<: *kbs
    profiles: ["secure"]
    # listen by service name: gossip hands it to the controller, which checks it in the certificate
    command: ["sim", "--scene", "${TASK:-pour}", "--robot", "${ROBOT:-pr2}", "--seed", "${SEED:-0}",
              "--lockstep", "--secure", "/certs", "--connect", "tls/reasoner-secure:7447",
              "--listen", "tls/sim-secure:7448"]
    volumes:
      - ./certs:/certs:ro
    depends_on:
      certs:
        condition: service_completed_successfully
      reasoner-secure:
        condition: service_started

  controller-secure:
    <<: *kbs
    profiles: ["secure"]
    command: ["controller", "--task", "${TASK:-pour}", "--robot", "${ROBOT:-pr2}", "--lockstep",
              "--secure", "/certs", "--connect", "tls/reasoner-secure:7447",
              "--listen", "tls/controller-secure:7449"]
    volumes:
      - ./certs:/certs:ro
    depends_on:
      certs:
        condition: service_completed_successfully
      reasoner-secure:
        condition: service_started
      sim-secure:
        condition: service_started
