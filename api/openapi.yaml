openapi: 3.1.0
info:
  title: claydem
  version: 0.1.0
  summary: DEM oedometer simulations of montmorillonite/kaolinite clays.
  description: |
    `claydem serve` queues job specs, computes them on a pool of solver threads (the
    `theory` model at once, the `dem` model in seconds to minutes) and keeps jobs, progress and
    results in an SQLite file that survives restarts.

    * Errors are JSON `{"error": "...", "field": "/json/pointer", "limit": "..."}` (schema
      `Error`): 400 malformed JSON, 401 missing token, 404 unknown job or no result yet,
      409 wrong state, 413 body over 1 MiB, 415 not `application/json`, 422 invalid spec or
      parameter (`field` names it; `limit` names an exceeded server limit), 503 queue full
      (with `Retry-After`).
    * When the server has a token (mandatory when it listens on a non-loopback address),
      every mutating route (POST, DELETE) requires `Authorization: Bearer <token>`.
    * Every response carries an `x-request-id` header (the client's, or a new UUID).
    * Every number in a JSON body is finite.
  license:
    name: MIT
servers:
  - url: http://127.0.0.1:8080
security:
  - {}
  - bearer: []
tags:
  - name: jobs
  - name: sweeps
  - name: service
  - name: page
paths:
  /api/jobs:
    post:
      tags: [jobs]
      operationId: submitJob
      summary: Submit a job spec.
      description: |
        The spec is validated (defaults filled in for absent fields; `{}` is valid) and checked
        against the server's limits (`max_particles`, `max_stages`, `max_steps_per_stage`: 422
        naming the field and the `limit`). A spec whose canonical form equals that of a job that already succeeded
        returns that job with 200 and no recomputation; otherwise a new job is queued (201), or
        503 when the queue is full.
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: '#/components/schemas/JobSpec' }
            examples:
              theory:
                summary: The theory model (instant), as api/examples/theory-30pct.json.
                value:
                  name: 30 % montmorillonite, 10 mM, theory
                  model: theory
                  mixture: { montmorillonite_fraction: 0.3 }
                  fluid: { concentration_mol_per_l: 0.01 }
              tinyDem:
                summary: A DEM job of 10 plates and three short stages (about a second).
                value:
                  model: dem
                  sample: { particles: 10, seed: 1 }
                  loading: { stages_kpa: [10, 100], unloading_kpa: [50] }
                  solver: { max_steps_per_stage: 3000 }
      responses:
        '200':
          description: 'Cache hit: the succeeded job with the same canonical spec.'
          headers:
            Location: { $ref: '#/components/headers/Location' }
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Job' }
          links:
            GetJob: { operationId: getJob, parameters: { id: '$response.body#/id' } }
            GetJobResult: { operationId: getJobResult, parameters: { id: '$response.body#/id' } }
            GetJobCurveCsv: { operationId: getJobCurveCsv, parameters: { id: '$response.body#/id' } }
            GetJobEvents: { operationId: getJobEvents, parameters: { id: '$response.body#/id' } }
            DeleteJob: { operationId: deleteJob, parameters: { id: '$response.body#/id' } }
        '201':
          description: The job was queued.
          headers:
            Location: { $ref: '#/components/headers/Location' }
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Job' }
          links:
            GetJob: { operationId: getJob, parameters: { id: '$response.body#/id' } }
            GetJobResult: { operationId: getJobResult, parameters: { id: '$response.body#/id' } }
            GetJobCurveCsv: { operationId: getJobCurveCsv, parameters: { id: '$response.body#/id' } }
            GetJobEvents: { operationId: getJobEvents, parameters: { id: '$response.body#/id' } }
            CancelJob: { operationId: cancelJob, parameters: { id: '$response.body#/id' } }
            DeleteJob: { operationId: deleteJob, parameters: { id: '$response.body#/id' } }
        '400': { $ref: '#/components/responses/Error' }
        '401': { $ref: '#/components/responses/Error' }
        '413': { $ref: '#/components/responses/Error' }
        '415': { $ref: '#/components/responses/Error' }
        '422': { $ref: '#/components/responses/Error' }
        '503': { $ref: '#/components/responses/QueueFull' }
    get:
      tags: [jobs]
      operationId: listJobs
      summary: List jobs, newest first.
      parameters:
        - name: status
          in: query
          schema: { $ref: '#/components/schemas/Status' }
        - name: limit
          in: query
          schema: { type: integer, minimum: 1, maximum: 500, default: 50 }
        - name: offset
          in: query
          schema: { type: integer, minimum: 0, maximum: 9223372036854775807, default: 0 }
      responses:
        '200':
          description: A page of jobs.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/JobList' }
        '422': { $ref: '#/components/responses/Error' }
  /api/jobs/{id}:
    parameters:
      - $ref: '#/components/parameters/JobId'
    get:
      tags: [jobs]
      operationId: getJob
      summary: A job with its status, progress, and result or error.
      responses:
        '200':
          description: The job.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Job' }
        '404': { $ref: '#/components/responses/Error' }
    delete:
      tags: [jobs]
      operationId: deleteJob
      summary: Delete a finished job.
      responses:
        '204': { description: Deleted. }
        '401': { $ref: '#/components/responses/Error' }
        '404': { $ref: '#/components/responses/Error' }
        '409': { $ref: '#/components/responses/Error' }
  /api/jobs/{id}/result:
    parameters:
      - $ref: '#/components/parameters/JobId'
    get:
      tags: [jobs]
      operationId: getJobResult
      summary: The result of a succeeded job.
      responses:
        '200':
          description: The result.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/JobResult' }
        '404':
          description: No such job, or no result (yet); `error` says which.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Error' }
  /api/jobs/{id}/curve.csv:
    parameters:
      - $ref: '#/components/parameters/JobId'
    get:
      tags: [jobs]
      operationId: getJobCurveCsv
      summary: The e–log σ' curve of a succeeded job as CSV.
      description: |
        Header `stage,branch,stress_kpa,measured_stress_kpa,void_ratio,converged,steps,unbalanced_ratio,max_overlap_ratio,final_overlap_ratio,mean_orientation_deg,coordination,collapsed,reason`,
        one row per stage.
      responses:
        '200':
          description: The curve.
          content:
            text/csv:
              schema: { type: string }
        '404': { $ref: '#/components/responses/Error' }
  /api/jobs/{id}/events:
    parameters:
      - $ref: '#/components/parameters/JobId'
      - name: Last-Event-ID
        in: header
        description: Resume after this event id (only newer events are sent).
        schema: { type: integer, minimum: 0, maximum: 18446744073709551615 }
    get:
      tags: [jobs]
      operationId: getJobEvents
      summary: Server-sent events of a job.
      description: |
        `text/event-stream` (works with `curl -N`). While the job waits or runs: `event: progress`
        with data `ProgressEvent`, at most about five a second. Then one final event, after which
        the stream ends: `event: result` with data `JobResult`, or `event: error` with data
        `ErrorEvent` (failed or cancelled). Every event has an `id:`, increasing over the job's
        life (also across server restarts); reconnecting with `Last-Event-ID` sends only newer
        events (the current progress if it changed, then the final event). A comment is sent
        every 15 s to keep the connection open.
      responses:
        '200':
          description: The event stream.
          content:
            text/event-stream:
              schema: { $ref: '#/components/schemas/JobEvent' }
        '400': { $ref: '#/components/responses/Error' }
        '404': { $ref: '#/components/responses/Error' }
  /api/jobs/{id}/cancel:
    parameters:
      - $ref: '#/components/parameters/JobId'
    post:
      tags: [jobs]
      operationId: cancelJob
      summary: Cancel a queued or running job.
      description: |
        A queued job is cancelled at once; a running solver is told to stop and the answer waits
        up to one second for it: 200 with the cancelled job, or 202 with the job still stopping.
      responses:
        '200':
          description: The cancelled job.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Job' }
        '202':
          description: The job is stopping.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Job' }
        '401': { $ref: '#/components/responses/Error' }
        '404': { $ref: '#/components/responses/Error' }
        '409': { $ref: '#/components/responses/Error' }
  /api/sweeps:
    post:
      tags: [sweeps]
      operationId: createSweep
      summary: Run a base spec at several montmorillonite fractions and seeds.
      description: |
        Each (fraction, seed) run is an ordinary job: seeds are `base.sample.seed + 0..seeds`.
        A run whose canonical spec already succeeded (or is queued or running) is reused, not
        queued again. The base is checked as a job spec, server limits included. The runs
        (fractions × seeds) must fit the queue's capacity (else 422 naming `/seeds`), and the
        queue must have room for all new runs (else 503).
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: '#/components/schemas/SweepRequest' }
            examples:
              theory:
                summary: Three fractions of the theory model (instant).
                value:
                  base: { model: theory, fluid: { concentration_mol_per_l: 0.01 } }
                  montmorillonite_fractions: [0, 0.5, 1]
      responses:
        '201':
          description: The sweep was created.
          headers:
            Location:
              description: Path of the sweep, `/api/sweeps/{id}`.
              schema: { type: string }
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Sweep' }
          links:
            GetSweep: { operationId: getSweep, parameters: { id: '$response.body#/id' } }
            GetSweepTableCsv: { operationId: getSweepTableCsv, parameters: { id: '$response.body#/id' } }
            GetSweepEvents: { operationId: getSweepEvents, parameters: { id: '$response.body#/id' } }
            GetFirstRun: { operationId: getJob, parameters: { id: '$response.body#/jobs/0/id' } }
            CancelFirstRun: { operationId: cancelJob, parameters: { id: '$response.body#/jobs/0/id' } }
        '400': { $ref: '#/components/responses/Error' }
        '401': { $ref: '#/components/responses/Error' }
        '413': { $ref: '#/components/responses/Error' }
        '415': { $ref: '#/components/responses/Error' }
        '422': { $ref: '#/components/responses/Error' }
        '503': { $ref: '#/components/responses/QueueFull' }
  /api/sweeps/{id}:
    parameters:
      - $ref: '#/components/parameters/SweepId'
    get:
      tags: [sweeps]
      operationId: getSweep
      summary: A sweep with its progress and table.
      responses:
        '200':
          description: The sweep.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Sweep' }
        '404': { $ref: '#/components/responses/Error' }
  /api/sweeps/{id}/events:
    parameters:
      - $ref: '#/components/parameters/SweepId'
      - name: Last-Event-ID
        in: header
        schema: { type: integer, minimum: 0, maximum: 18446744073709551615 }
    get:
      tags: [sweeps]
      operationId: getSweepEvents
      summary: Server-sent events of a sweep.
      description: |
        `event: progress` (data `SweepProgressEvent`) whenever one of its runs advances, then
        one `event: result` (data `Sweep`) when every run has finished, after which the stream
        ends. Ids increase; `Last-Event-ID` resumes.
      responses:
        '200':
          description: The event stream.
          content:
            text/event-stream:
              schema: { $ref: '#/components/schemas/SweepEvent' }
        '400': { $ref: '#/components/responses/Error' }
        '404': { $ref: '#/components/responses/Error' }
  /api/sweeps/{id}/table.csv:
    parameters:
      - $ref: '#/components/parameters/SweepId'
    get:
      tags: [sweeps]
      operationId: getSweepTableCsv
      summary: The sweep table as CSV.
      description: |
        Header `montmorillonite_fraction,runs,cc_mean,cc_std,cc_estimates,cs_mean,cs_std,cs_estimates,theory_cc,theory_cs`;
        empty cells where a value is absent; `*_estimates` counts the runs whose fit spans stages
        that did not converge.
      responses:
        '200':
          description: The table.
          content:
            text/csv:
              schema: { type: string }
        '404': { $ref: '#/components/responses/Error' }
  /api/predict:
    get:
      tags: [sweeps]
      operationId: predict
      summary: Cc and Cs of a mixture from the finished runs, interpolation or theory.
      description: |
        The parameters describe a DEM spec (defaults elsewhere). Short names:
        `montmorillonite_fraction` (required), `concentration_mol_per_l`, `valence`,
        `temperature_k`, `relative_permittivity`, `boundary_condition`, `particles`, `fabric`;
        any other spec field by its dotted path, e.g. `solver.max_steps_per_stage=5000`.
        The answer's `source` is `dem` when finished DEM runs of exactly this spec exist (any
        seed: mean, and the standard deviation as `spread`), `interpolated` (PCHIP through
        the per-fraction means of the finished DEM runs of the same family — same spec but
        fraction and seed — between the two fractions that bracket it, never outside their
        values, never extrapolated), else `theory`. `refine=true` queues the DEM runs of this
        spec with `seeds` seeds (default 1) that are neither done nor in flight and lists
        their ids in `jobs`; it needs the token when the server has one. Bad parameters get
        422 naming the parameter in `field`. The spec is checked against the server's limits
        whether or not it is refined: `particles` (default 200) at most `max_particles`, and
        its stages, the default programme's 13 (a query parameter cannot give a list), at most
        `max_stages`, and `solver.max_steps_per_stage` (default 50000) at most
        `max_steps_per_stage`.
      parameters:
        - { name: montmorillonite_fraction, in: query, required: true, schema: { type: number, minimum: 0, maximum: 1 } }
        - { name: concentration_mol_per_l, in: query, schema: { type: number, minimum: 1.0e-7, maximum: 1 } }
        - { name: valence, in: query, schema: { type: integer, minimum: 1, maximum: 3 } }
        - { name: temperature_k, in: query, schema: { type: number, minimum: 250, maximum: 450 } }
        - { name: relative_permittivity, in: query, schema: { type: number, minimum: 1, maximum: 200 } }
        - { name: boundary_condition, in: query, schema: { enum: [constant_potential, constant_charge] } }
        - { name: particles, in: query, description: 'Default 200; at most the server''s `max_particles`.', schema: { type: integer, minimum: 1, maximum: 1000000 } }
        - { name: fabric, in: query, schema: { enum: [random, parallel] } }
        - { name: refine, in: query, schema: { type: boolean, default: false } }
        - { name: seeds, in: query, description: 'Runs queued with refine=true (503 when the queue has no room for them).', schema: { type: integer, minimum: 1, maximum: 20, default: 1 } }
      responses:
        '200':
          description: The prediction.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Prediction' }
        '401': { $ref: '#/components/responses/Error' }
        '422': { $ref: '#/components/responses/Error' }
        '503': { $ref: '#/components/responses/QueueFull' }
  /healthz:
    get:
      tags: [service]
      operationId: health
      summary: Liveness and queue state.
      responses:
        '200':
          description: The server is up.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Health' }
  /metrics:
    get:
      tags: [service]
      operationId: metrics
      summary: Prometheus metrics (text format 0.0.4).
      description: |
        `claydem_queue_depth`, `claydem_queue_capacity`, `claydem_jobs_running`,
        `claydem_workers`, `claydem_jobs_finished_total{status}`, `claydem_jobs_stored{status}`,
        `claydem_solver_segment_steps_total`, `claydem_solver_seconds_total`,
        `claydem_solver_segment_steps_per_second`.
      responses:
        '200':
          description: The metrics.
          content:
            text/plain:
              schema: { type: string }
  /api/openapi.yaml:
    get:
      tags: [service]
      operationId: openapi
      summary: This document.
      responses:
        '200':
          description: The OpenAPI document.
          content:
            application/yaml:
              schema:
                type: object
                required: [openapi, info, paths, components]
  /:
    get:
      tags: [page]
      operationId: statusPage
      summary: The status page.
      responses:
        '200':
          description: index.html
          content:
            text/html:
              schema: { type: string }
  /static/{path}:
    get:
      tags: [page]
      operationId: staticFile
      summary: A file of the status page (the router's `/static/{*path}`).
      parameters:
        - name: path
          in: path
          required: true
          description: Path under static/, may contain `/`.
          schema: { type: string }
          examples:
            script: { value: app.js }
            style: { value: style.css }
      responses:
        '200':
          description: The file, with its content type.
          content:
            '*/*':
              schema: { type: string }
        '404': { $ref: '#/components/responses/Error' }
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
      description: Required on POST and DELETE routes when the server has a token.
  headers:
    Location:
      description: Path of the job, `/api/jobs/{id}`.
      schema: { type: string }
  parameters:
    JobId:
      name: id
      in: path
      required: true
      schema: { type: string, format: uuid }
    SweepId:
      name: id
      in: path
      required: true
      schema: { type: string, format: uuid }
  responses:
    Error:
      description: An error.
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
    QueueFull:
      description: The queue is full; retry after `Retry-After` seconds.
      headers:
        Retry-After:
          schema: { type: integer, minimum: 1 }
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
  schemas:
    Error:
      type: object
      required: [error]
      additionalProperties: false
      properties:
        error: { type: string, description: What went wrong. }
        field:
          type: string
          description: JSON pointer into the spec (`""` for the whole document) or the name of the query parameter or header.
        limit:
          type: string
          enum: [max_particles, max_stages, max_steps_per_stage]
          description: The server limit that was exceeded.
    Status:
      type: string
      enum: [queued, running, succeeded, failed, cancelled]
    Model:
      type: string
      enum: [theory, dem]
    ProgressView:
      type: object
      required: [stage, stages, step, void_ratio, unbalanced_ratio, fraction]
      additionalProperties: false
      properties:
        stage: { type: integer, minimum: 0, description: Current stage (0-based). }
        stages: { type: integer, minimum: 0 }
        step: { type: integer, minimum: 0, description: Steps done in the current stage. }
        void_ratio: { type: [number, 'null'] }
        unbalanced_ratio: { type: [number, 'null'] }
        fraction: { type: number, minimum: 0, maximum: 1, description: Fraction of the job done. }
    JobFields:
      type: object
      required: [id, status, name, model, spec_hash, montmorillonite_fraction, seed, sweep_id, created_at,
        started_at, finished_at, progress, stage, stages, current, attempts, cc, cs, error]
      properties:
        id: { type: string, format: uuid }
        status: { $ref: '#/components/schemas/Status' }
        name: { type: string }
        model: { $ref: '#/components/schemas/Model' }
        spec_hash: { type: string, pattern: '^[0-9a-f]{64}$', description: SHA-256 of the canonical spec (the cache key). }
        montmorillonite_fraction: { type: number, minimum: 0, maximum: 1 }
        seed: { type: integer, minimum: 0 }
        sweep_id: { type: [string, 'null'] }
        created_at: { type: string, format: date-time }
        started_at: { type: [string, 'null'], format: date-time }
        finished_at: { type: [string, 'null'], format: date-time }
        progress: { type: number, minimum: 0, maximum: 1 }
        stage: { type: [integer, 'null'], minimum: 0, description: Current (or last) stage, 0-based. }
        stages: { type: [integer, 'null'], minimum: 0 }
        current:
          description: The last progress report (null before the job starts).
          oneOf:
            - { $ref: '#/components/schemas/ProgressView' }
            - { type: 'null' }
        attempts: { type: integer, minimum: 0, description: 'Times the job was started. A DEM job started again after an interruption resumes from the checkpoint it kept last: after each stage and every 5000 steps within one.' }
        cc: { type: [number, 'null'], description: Compression index when succeeded. }
        cs: { type: [number, 'null'], description: Swelling index when succeeded. }
        error: { type: [string, 'null'], description: Why the job failed or was cancelled. }
    JobSummary:
      allOf:
        - { $ref: '#/components/schemas/JobFields' }
      unevaluatedProperties: false
    Job:
      allOf:
        - { $ref: '#/components/schemas/JobFields' }
        - type: object
          required: [spec, result]
          properties:
            spec: { $ref: '#/components/schemas/JobSpec' }
            result:
              description: The result when succeeded, else null.
              oneOf:
                - { $ref: '#/components/schemas/JobResult' }
                - { type: 'null' }
      unevaluatedProperties: false
    JobList:
      type: object
      required: [jobs, total, limit, offset, next_offset]
      additionalProperties: false
      properties:
        jobs:
          type: array
          items: { $ref: '#/components/schemas/JobSummary' }
        total: { type: integer, minimum: 0, description: Jobs matching the filter. }
        limit: { type: integer, minimum: 1 }
        offset: { type: integer, minimum: 0 }
        next_offset: { type: [integer, 'null'], description: Offset of the next page, null on the last. }
    Health:
      type: object
      required: [status, version, solver_revision, workers, queue_depth, queue_capacity, running]
      additionalProperties: false
      properties:
        status: { const: ok }
        version: { type: string }
        solver_revision:
          type: integer
          minimum: 1
          description: >-
            Revision of the computation, raised by every change of the solver that moves a
            result. It is part of every spec hash, so results stored by another revision are
            neither cache hits nor inputs of predictions.
        workers: { type: integer, minimum: 1 }
        queue_depth: { type: integer, minimum: 0 }
        queue_capacity: { type: integer, minimum: 1 }
        running: { type: integer, minimum: 0 }
    JobEvent:
      description: One server-sent event of a job (each event of the stream; OpenAPI 3.1 style).
      type: object
      required: [event, id, data]
      properties:
        event: { enum: [progress, result, error] }
        id: { type: string, pattern: '^[0-9]+$' }
        data:
          type: string
          description: JSON text, a `ProgressEvent`, `JobResult` or `ErrorEvent` by `event`.
          contentMediaType: application/json
          contentSchema:
            oneOf:
              - { $ref: '#/components/schemas/ProgressEvent' }
              - { $ref: '#/components/schemas/JobResult' }
              - { $ref: '#/components/schemas/ErrorEvent' }
    SweepEvent:
      description: One server-sent event of a sweep.
      type: object
      required: [event, id, data]
      properties:
        event: { enum: [progress, result] }
        id: { type: string, pattern: '^[0-9]+$' }
        data:
          type: string
          description: JSON text, a `SweepProgressEvent` or `Sweep` by `event`.
          contentMediaType: application/json
          contentSchema:
            oneOf:
              - { $ref: '#/components/schemas/SweepProgressEvent' }
              - { $ref: '#/components/schemas/Sweep' }
    ProgressEvent:
      description: Data of an SSE `progress` event.
      type: object
      required: [job, status, fraction, current]
      additionalProperties: false
      properties:
        job: { type: string, format: uuid }
        status: { $ref: '#/components/schemas/Status' }
        fraction: { type: number, minimum: 0, maximum: 1 }
        current:
          oneOf:
            - { $ref: '#/components/schemas/ProgressView' }
            - { type: 'null' }
    ErrorEvent:
      description: Data of the final SSE `error` event.
      type: object
      required: [job, status, error]
      additionalProperties: false
      properties:
        job: { type: string, format: uuid }
        status: { enum: [failed, cancelled] }
        error: { type: string }
    MeanStd:
      type: object
      required: [mean, std, n, estimates]
      additionalProperties: false
      properties:
        mean: { type: number }
        std: { type: number, minimum: 0, description: Sample standard deviation (0 for one run). }
        n: { type: integer, minimum: 1 }
        estimates: { type: integer, minimum: 0, description: 'How many of the n values are estimates: their fit spans stages that did not converge (IndexFit.unconverged_points > 0).' }
    TheoryIndices:
      type: object
      required: [cc, cs]
      additionalProperties: false
      properties:
        cc: { type: [number, 'null'] }
        cs: { type: [number, 'null'] }
    SweepRequest:
      type: object
      required: [montmorillonite_fractions]
      additionalProperties: false
      properties:
        base: { $ref: '#/components/schemas/JobSpec' }
        montmorillonite_fractions:
          type: array
          description: Distinct fractions (two within 1e-9 of each other are the same one, 422).
          minItems: 1
          maxItems: 101
          uniqueItems: true
          items: { type: number, minimum: 0, maximum: 1 }
        seeds:
          type: integer
          description: Runs per fraction; fractions × seeds must fit the server's queue capacity.
          minimum: 1
          maximum: 20
          default: 1
    SweepRow:
      type: object
      required: [montmorillonite_fraction, runs, cc, cs, theory]
      additionalProperties: false
      properties:
        montmorillonite_fraction: { type: number, minimum: 0, maximum: 1 }
        runs: { type: integer, minimum: 0, description: Succeeded runs at this fraction. }
        cc:
          oneOf:
            - { $ref: '#/components/schemas/MeanStd' }
            - { type: 'null' }
        cs:
          oneOf:
            - { $ref: '#/components/schemas/MeanStd' }
            - { type: 'null' }
        theory: { $ref: '#/components/schemas/TheoryIndices' }
    SweepRuns:
      type: object
      required: [total, distinct_jobs, finished, succeeded, failed, cancelled, deleted]
      additionalProperties: false
      properties:
        total: { type: integer, minimum: 0 }
        distinct_jobs: { type: integer, minimum: 0 }
        finished: { type: integer, minimum: 0 }
        succeeded: { type: integer, minimum: 0 }
        failed: { type: integer, minimum: 0 }
        cancelled: { type: integer, minimum: 0 }
        deleted: { type: integer, minimum: 0 }
    Sweep:
      type: object
      required: [id, created_at, status, progress, base, montmorillonite_fractions, seeds, runs, table, jobs]
      additionalProperties: false
      properties:
        id: { type: string, format: uuid }
        created_at: { type: string, format: date-time }
        status: { enum: [running, finished] }
        progress: { type: number, minimum: 0, maximum: 1 }
        base: { $ref: '#/components/schemas/JobSpec' }
        montmorillonite_fractions: { type: array, items: { type: number } }
        seeds: { type: integer, minimum: 1 }
        runs: { $ref: '#/components/schemas/SweepRuns' }
        table:
          type: array
          items: { $ref: '#/components/schemas/SweepRow' }
        jobs:
          type: array
          items:
            type: object
            required: [id, montmorillonite_fraction, seed, status, cc, cs, cc_estimate, cs_estimate]
            additionalProperties: false
            properties:
              id: { type: string, format: uuid }
              montmorillonite_fraction: { type: number }
              seed: { type: integer, minimum: 0 }
              status: { enum: [queued, running, succeeded, failed, cancelled, deleted] }
              cc: { type: [number, 'null'] }
              cs: { type: [number, 'null'] }
              cc_estimate:
                type: [boolean, 'null']
                description: Whether this run's Cc fits stages that did not converge (null without a Cc).
              cs_estimate:
                type: [boolean, 'null']
                description: Whether this run's Cs fits stages that did not converge (null without a Cs).
    SweepProgressEvent:
      description: Data of a sweep's SSE `progress` event.
      type: object
      required: [sweep, status, progress, runs]
      additionalProperties: false
      properties:
        sweep: { type: string, format: uuid }
        status: { const: running }
        progress: { type: number, minimum: 0, maximum: 1 }
        runs: { $ref: '#/components/schemas/SweepRuns' }
    Prediction:
      type: object
      required: [montmorillonite_fraction, cc, cs, source, runs, spread, estimates, theory, jobs, notes]
      additionalProperties: false
      properties:
        montmorillonite_fraction: { type: number, minimum: 0, maximum: 1 }
        cc: { type: [number, 'null'] }
        cs: { type: [number, 'null'] }
        source: { enum: [dem, interpolated, theory] }
        runs: { type: integer, minimum: 0, description: DEM runs the answer rests on. }
        spread:
          description: Standard deviation over seeds (dem) or the larger of the two neighbours' (interpolated); null for theory.
          oneOf:
            - type: object
              required: [cc, cs]
              additionalProperties: false
              properties:
                cc: { type: [number, 'null'] }
                cs: { type: [number, 'null'] }
            - { type: 'null' }
        estimates:
          description: Of the DEM runs behind Cc and behind Cs, how many fit stages that did not converge (an answer resting on any is an estimate); null for theory.
          oneOf:
            - type: object
              required: [cc, cs]
              additionalProperties: false
              properties:
                cc: { type: integer, minimum: 0 }
                cs: { type: integer, minimum: 0 }
            - { type: 'null' }
        theory: { $ref: '#/components/schemas/TheoryIndices' }
        jobs:
          type: array
          description: With refine=true, the DEM runs queued or already in flight.
          items: { type: string, format: uuid }
        notes:
          type: array
          description: "What to know before trusting the answer, in words: that it is the theory's reversible bound (its Cs equals its Cc) or interpolated between neighbouring fractions, that its runs fit stages that did not converge, or that they are small random samples whose size still decides Cc and Cs. Empty when none applies."
          items: { type: string }
    IndexFit:
      type: object
      description: Least-squares slope −Δe/Δlog10 σ' over a stress range.
      required: [value, from_kpa, to_kpa, r2, points, unconverged_points]
      additionalProperties: false
      properties:
        value: { type: number }
        from_kpa: { type: number }
        to_kpa: { type: number }
        r2: { type: number }
        points: { type: integer, minimum: 0 }
        unconverged_points: { type: integer, minimum: 0, description: 'How many of the fitted stages did not converge; a fit with any is an estimate from budget-bound states (the result''s warnings say so).' }
    StagePoint:
      type: object
      required: [stress_kpa, measured_stress_kpa, void_ratio, branch, converged, steps, unbalanced_ratio,
        max_overlap_ratio, final_overlap_ratio, mean_orientation_deg, coordination, collapsed]
      additionalProperties: false
      properties:
        stress_kpa: { type: number, description: Target vertical effective stress, kPa. }
        measured_stress_kpa: { type: number, description: Stress on the top platen at the end of the stage, kPa. }
        void_ratio: { type: number }
        branch: { enum: [loading, unloading] }
        converged: { type: boolean }
        reason: { type: string, description: Why the stage did not converge (absent when it did). }
        steps: { type: integer, minimum: 0 }
        unbalanced_ratio: { type: number }
        max_overlap_ratio: { type: number, minimum: 0, description: 'Largest contact overlap / thinner plate thickness over every step of the stage, transients included.' }
        final_overlap_ratio: { type: number, minimum: 0, description: 'The same at the last step of the stage; at a converged stage within 1.1 × solver.max_overlap_ratio (the contact stiffness is raised until it is).' }
        mean_orientation_deg: { type: number }
        coordination: { type: number }
        collapsed: { type: boolean }
        conservative_from_step: { type: integer, minimum: 0, description: 'Under solver.strip_rule hybrid, the step from which the stage ran under the conservative rule because it had stalled under the ray rule (absent when it did not).' }
    JobResult:
      type: object
      required: [model, curve, cc, cs, particles, segment_steps, wall_time_s, warnings]
      additionalProperties: false
      properties:
        model: { $ref: '#/components/schemas/Model' }
        curve:
          type: array
          items: { $ref: '#/components/schemas/StagePoint' }
        cc:
          description: >-
            Compression index (null with fewer than 2 loading points): fitted over the longest
            tail of the loading branch (at least 3 points) with R² ≥ 0.99, else its last 3 points.
          oneOf:
            - { $ref: '#/components/schemas/IndexFit' }
            - { type: 'null' }
        cs:
          description: >-
            Swelling index (null without an unloading branch): by the same rule over the
            unloading branch from the last loading point, the longest run from that peak (at
            least 3 points) with R² ≥ 0.99, else its first 3 points.
          oneOf:
            - { $ref: '#/components/schemas/IndexFit' }
            - { type: 'null' }
        particles:
          type: object
          required: [montmorillonite, kaolinite]
          additionalProperties: false
          properties:
            montmorillonite: { type: integer, minimum: 0 }
            kaolinite: { type: integer, minimum: 0 }
        segment_steps: { type: integer, minimum: 0, description: Bodies × steps summed over stages. }
        wall_time_s: { type: number, minimum: 0 }
        warnings:
          type: array
          description: 'What to know before trusting the result, one sentence each: a mineral with fewer than 10 plates, a random fabric of 80 plates or fewer (its indices still depend on the sample''s size), a stage that did not converge, an index that fits unconverged stages or has the wrong sign.'
          items: { type: string }
    MineralSpec:
      type: object
      description: Optional per-mineral overrides; absent (or null) fields take the mineral's defaults.
      additionalProperties: false
      properties:
        specific_surface_m2_per_g:
          type: [number, 'null']
          exclusiveMinimum: 0
          maximum: 3000
          description: Without `thickness_nm`, specific_surface_m2_per_g × specific_gravity (given or default) must be from 2 to 20000, so that the default thickness 2000/(S·Gs) nm is in range.
        cec_meq_per_100g: { type: [number, 'null'], exclusiveMinimum: 0, maximum: 1000 }
        specific_gravity: { type: [number, 'null'], minimum: 1, maximum: 10 }
        length_nm: { type: [number, 'null'], minimum: 5, maximum: 100000 }
        thickness_nm:
          type: [number, 'null']
          minimum: 0.1
          maximum: 1000
          description: Default 2000/(S·Gs) nm (paper Eq. 5), which must fall in the same range.
        hamaker_j: { type: [number, 'null'], minimum: 0, maximum: 1.0e-18 }
        flexible: { type: [boolean, 'null'] }
        segments: { type: [integer, 'null'], minimum: 1, maximum: 64 }
        layers_per_particle: { type: [integer, 'null'], minimum: 1, maximum: 100 }
        youngs_modulus_gpa: { type: [number, 'null'], exclusiveMinimum: 0, maximum: 10000 }
    JobSpec:
      type: object
      description: |
        What to compute. Every field is optional (`{}` is valid) and unknown fields are rejected
        with 422; see physics.md for the defaults. The ranges below are the admissible ones;
        beyond them the server checks what a schema cannot say (422 naming the field): loading
        stages strictly increasing, unloading stages strictly decreasing below the last loading
        stage, a mineral's derived default thickness in range, and its own limits on
        `sample.particles` (`max_particles`), the number of stages (`max_stages`) and
        `solver.max_steps_per_stage` (`max_steps_per_stage`).
      additionalProperties: false
      properties:
        name: { type: string, maxLength: 200 }
        model: { $ref: '#/components/schemas/Model' }
        van_der_waals: { type: boolean }
        mixture:
          type: object
          additionalProperties: false
          properties:
            montmorillonite_fraction: { type: number, minimum: 0, maximum: 1 }
        fluid:
          type: object
          additionalProperties: false
          properties:
            concentration_mol_per_l: { type: number, minimum: 1.0e-7, maximum: 1 }
            valence: { type: integer, minimum: 1, maximum: 3 }
            temperature_k: { type: number, minimum: 250, maximum: 450 }
            relative_permittivity: { type: number, minimum: 1, maximum: 200 }
            boundary_condition: { enum: [constant_potential, constant_charge] }
        minerals:
          type: object
          additionalProperties: false
          properties:
            montmorillonite: { $ref: '#/components/schemas/MineralSpec' }
            kaolinite: { $ref: '#/components/schemas/MineralSpec' }
        sample:
          type: object
          additionalProperties: false
          properties:
            particles:
              type: integer
              minimum: 1
              maximum: 1000000
              description: Plates in the sample (default 200); at most the server's `max_particles` (`claydem serve --max-particles`, default 5000), else 422 with `limit`.
            seed: { type: integer, minimum: 0, maximum: 18446744073709551615 }
            fabric: { enum: [random, parallel] }
            lateral_boundary: { enum: [periodic, walls] }
            initial_void_ratio: { type: [number, 'null'], minimum: 0.5, maximum: 200 }
        loading:
          type: object
          description: At most 1000 stages in all (loading + unloading), and at most the server's `max_stages` (`claydem serve --max-stages`, default 64), else 422 with `limit`; the default programme has 8 + 5 = 13.
          additionalProperties: false
          properties:
            stages_kpa:
              type: array
              description: Strictly increasing. Default [10, 20, 50, 100, 200, 400, 800, 1600].
              minItems: 1
              maxItems: 1000
              items: { type: number, exclusiveMinimum: 0, maximum: 1.0e7 }
            unloading_kpa:
              type: array
              description: Strictly decreasing, each below the last loading stage. Default [800, 400, 200, 100, 50].
              maxItems: 1000
              items: { type: number, exclusiveMinimum: 0, maximum: 1.0e7 }
        solver:
          type: object
          additionalProperties: false
          properties:
            scheme: { enum: [fire, cundall, adaptive], description: 'Relaxation scheme; default adaptive (Cundall damping whose coefficient eases from `damping` toward 0.3 while the bodies move with their forces); cundall is plain Cundall damping at `damping`.' }
            damping: { type: number, minimum: 0, maximum: 0.99 }
            tolerance: { type: number, minimum: 1.0e-9, maximum: 0.5 }
            max_steps_per_stage: { type: integer, minimum: 1, maximum: 1000000000, description: 'Step budget of each stage (default 50000); at most the server''s `max_steps_per_stage` (`claydem serve --max-steps-per-stage`, default 200000), else 422 with `limit`.' }
            time_step_factor: { type: [number, 'null'], minimum: 1.0e-3, maximum: 1, description: 'Fraction of the critical step; absent or null, the scheme''s own (0.35 adaptive and cundall, 0.2 fire).' }
            strips_per_face: { type: [integer, 'null'], minimum: 1, maximum: 1000 }
            friction_coefficient: { type: number, minimum: 0, maximum: 10 }
            max_overlap_ratio: { type: number, minimum: 1.0e-4, maximum: 0.5 }
            strip_rule: { enum: [ray, conservative, hybrid], description: 'How strip pressures become forces: ray (physics.md §5: P·Δs along each strip''s ray), conservative (the exact gradient of the strip energy ½W(h)Δs, which conserves energy and adds sideways forces where faces end), or hybrid (default: ray, and conservative for the rest of any stage whose unbalanced ratio has not halved within stall_window_steps).' }
            stall_window_steps: { type: integer, minimum: 50, maximum: 1000000000, description: 'Under strip_rule hybrid, the steps within which a stage must halve its best unbalanced ratio, else it finishes under the conservative rule (default 5000; ignored under the other rules). Part of the cache key.' }
            threads: { type: [integer, 'null'], minimum: 1, maximum: 256 }
