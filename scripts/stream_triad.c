/* Memory bandwidth of this machine, for docs/performance.md ("Ids in space"): a STREAM
 * triad c[i] = a[i] + 1.5 b[i] over 40e6 doubles (960 MB), best of 5 passes.
 * Run one process and two at once:
 *   gcc -O2 -o /tmp/stream_triad scripts/stream_triad.c
 *   /tmp/stream_triad; (/tmp/stream_triad & /tmp/stream_triad; wait)
 * GB/s counts 24 bytes per element (two reads, one write); with the write-allocate read
 * of c the traffic is a third more. */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#define N (40L * 1000 * 1000)

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(void) {
    double *a = malloc(N * sizeof *a), *b = malloc(N * sizeof *b), *c = malloc(N * sizeof *c);
    if (!a || !b || !c) return 1;
    for (long i = 0; i < N; i++) { a[i] = 1.0; b[i] = 2.0; c[i] = 0.0; }
    double best = 1e30;
    for (int r = 0; r < 5; r++) {
        double t = now();
        for (long i = 0; i < N; i++) c[i] = a[i] + 1.5 * b[i];
        t = now() - t;
        if (t < best) best = t;
    }
    printf("triad %.1f GB/s (24 bytes per element)\n", 24.0 * N / best / 1e9);
    return c[7] == 4.0 ? 0 : 1;
}
