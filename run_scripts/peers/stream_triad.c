/* STREAM-like triad a[i] = b[i] + s*c[i]: the memory bandwidth of this machine for one
 * process and for P processes at once (part of run_scripts/peers/machine_limit.sh).
 *
 *   gcc -O2 -march=native -pthread -o stream_triad stream_triad.c
 *   ./stream_triad [-p P] [-n N] [-r REPS] [-f FACTOR] [--no-pin]
 *
 * -p P      processes (default 1). The program forks P children; each allocates and
 *           first-touches its own three arrays, and before every repetition all of them
 *           meet at a process-shared pthread barrier, so every timed repetition of one
 *           process runs while the others run theirs (no process gets a repetition
 *           alone because another finished early).
 * -n N      elements per array (default: the three arrays together FACTOR times the
 *           last-level cache, read from /sys/devices/system/cpu/cpu0/cache).
 * -f FACTOR default 4.
 * -r REPS   repetitions (default 20); each process keeps its best (shortest) one.
 * --no-pin  do not pin child k to CPU k (mod the CPU count); pinned by default.
 *
 * Bytes are counted as STREAM counts them: 3 x 8 bytes per element per repetition (two
 * reads and one write; the write-allocate read of a[] is not counted).
 *
 * Output: "key value" lines on stdout, read by machine_limit.sh:
 *   llc_bytes, llc_level, n, array_mib, reps, procs, and per process
 *   proc K best_GBps ... ; then
 *   aggregate_GBps   sum over processes of each one's best-repetition bandwidth
 *   concurrent_GBps  best over repetitions of P*bytes / (slowest process's time in it)
 * No OpenMP: one thread per process.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <pthread.h>
#include <sched.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define MAX_PROCS 64
#define MAX_REPS 1000

struct shared {
    pthread_barrier_t barrier;
    double t[MAX_PROCS][MAX_REPS]; /* seconds of each repetition of each process */
    double checksum[MAX_PROCS];
    int failed[MAX_PROCS];
};

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Size in bytes of the highest-level data/unified cache of cpu0, and its level; 0 if unknown. */
static long long last_level_cache(int *level_out)
{
    long long best = 0;
    int best_level = 0;
    for (int idx = 0; idx < 16; idx++) {
        char path[256], buf[64];
        int level = 0;
        snprintf(path, sizeof path, "/sys/devices/system/cpu/cpu0/cache/index%d/level", idx);
        FILE *f = fopen(path, "r");
        if (!f)
            continue;
        if (fscanf(f, "%d", &level) != 1)
            level = 0;
        fclose(f);
        snprintf(path, sizeof path, "/sys/devices/system/cpu/cpu0/cache/index%d/type", idx);
        f = fopen(path, "r");
        if (f) {
            if (fscanf(f, "%63s", buf) == 1 && strcmp(buf, "Instruction") == 0) {
                fclose(f);
                continue;
            }
            fclose(f);
        }
        snprintf(path, sizeof path, "/sys/devices/system/cpu/cpu0/cache/index%d/size", idx);
        f = fopen(path, "r");
        if (!f)
            continue;
        long long size = 0;
        char unit = 0;
        if (fscanf(f, "%lld%c", &size, &unit) >= 1) {
            if (unit == 'K' || unit == 'k')
                size *= 1024LL;
            else if (unit == 'M' || unit == 'm')
                size *= 1024LL * 1024LL;
            else if (unit == 'G' || unit == 'g')
                size *= 1024LL * 1024LL * 1024LL;
        }
        fclose(f);
        if (level > best_level || (level == best_level && size > best)) {
            best_level = level;
            best = size;
        }
    }
    *level_out = best_level;
    return best;
}

/* The kernel, out of line so that the compiler cannot merge repetitions. */
__attribute__((noinline)) static void triad(double *restrict a, const double *restrict b,
                                            const double *restrict c, double s, long n)
{
    for (long i = 0; i < n; i++)
        a[i] = b[i] + s * c[i];
}

static int child(struct shared *sh, int k, int procs, long n, int reps, int pin)
{
    if (pin) {
        long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET((int)(k % (ncpu > 0 ? ncpu : 1)), &set);
        sched_setaffinity(0, sizeof set, &set); /* best effort */
    }
    size_t bytes = (size_t)n * sizeof(double);
    size_t rounded = (bytes + 4095) / 4096 * 4096;
    double *a = aligned_alloc(4096, rounded), *b = aligned_alloc(4096, rounded), *c = aligned_alloc(4096, rounded);
    int ok = a && b && c;
    if (ok) {
        /* first touch by this process (its own pages) */
        for (long i = 0; i < n; i++) {
            a[i] = 0.0;
            b[i] = 1.0;
            c[i] = 2.0;
        }
    }
    sh->failed[k] = !ok;
    const double s = 3.0;
    for (int r = 0; r < reps; r++) {
        pthread_barrier_wait(&sh->barrier); /* every process waits here, even a failed one */
        if (!ok) {
            sh->t[k][r] = 0.0;
            continue;
        }
        double t0 = now();
        triad(a, b, c, s, n);
        sh->t[k][r] = now() - t0;
    }
    pthread_barrier_wait(&sh->barrier);
    if (ok) {
        double sum = 0.0;
        for (long i = 0; i < n; i += 4096)
            sum += a[i];
        sh->checksum[k] = sum; /* 1 + 3*2 = 7 per sampled element: keeps the stores live */
    }
    free(a), free(b), free(c);
    (void)procs;
    return ok ? 0 : 1;
}

int main(int argc, char **argv)
{
    int procs = 1, reps = 20, pin = 1;
    long n = 0;
    double factor = 4.0;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "-p") && i + 1 < argc)
            procs = atoi(argv[++i]);
        else if (!strcmp(argv[i], "-n") && i + 1 < argc)
            n = atol(argv[++i]);
        else if (!strcmp(argv[i], "-r") && i + 1 < argc)
            reps = atoi(argv[++i]);
        else if (!strcmp(argv[i], "-f") && i + 1 < argc)
            factor = atof(argv[++i]);
        else if (!strcmp(argv[i], "--no-pin"))
            pin = 0;
        else {
            fprintf(stderr, "usage: %s [-p PROCS] [-n N] [-r REPS] [-f FACTOR] [--no-pin]\n", argv[0]);
            return 2;
        }
    }
    if (procs < 1 || procs > MAX_PROCS || reps < 1 || reps > MAX_REPS) {
        fprintf(stderr, "stream_triad: procs must be 1..%d and reps 1..%d\n", MAX_PROCS, MAX_REPS);
        return 2;
    }
    int llc_level = 0;
    long long llc = last_level_cache(&llc_level);
    if (n <= 0) {
        if (llc <= 0) {
            fprintf(stderr, "stream_triad: no cache size in /sys; give -n\n");
            return 2;
        }
        n = (long)(factor * (double)llc / (3.0 * sizeof(double))) + 1;
    }
    printf("llc_bytes %lld\nllc_level %d\nn %ld\narray_mib %.1f\nthree_arrays_over_llc %.2f\nreps %d\nprocs %d\npinned %d\n",
           llc, llc_level, n, n * 8.0 / 1048576.0, llc > 0 ? 3.0 * 8.0 * n / (double)llc : 0.0, reps, procs, pin);
    fflush(stdout);

    struct shared *sh = mmap(NULL, sizeof *sh, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
    if (sh == MAP_FAILED) {
        perror("mmap");
        return 1;
    }
    memset(sh, 0, sizeof *sh);
    pthread_barrierattr_t attr;
    pthread_barrierattr_init(&attr);
    if (pthread_barrierattr_setpshared(&attr, PTHREAD_PROCESS_SHARED) != 0 ||
        pthread_barrier_init(&sh->barrier, &attr, (unsigned)procs) != 0) {
        fprintf(stderr, "stream_triad: no process-shared barrier\n");
        return 1;
    }
    pid_t pids[MAX_PROCS];
    for (int k = 0; k < procs; k++) {
        pids[k] = fork();
        if (pids[k] < 0) {
            perror("fork");
            return 1; /* children already started block at the barrier; they die with us */
        }
        if (pids[k] == 0)
            _exit(child(sh, k, procs, n, reps, pin));
    }
    int bad = 0;
    for (int k = 0; k < procs; k++) {
        int status = 0;
        waitpid(pids[k], &status, 0);
        if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || sh->failed[k])
            bad = 1;
    }
    if (bad) {
        fprintf(stderr, "stream_triad: a process failed (out of memory for 3 x %.0f MiB?)\n", n * 8.0 / 1048576.0);
        return 1;
    }
    const double bytes = 3.0 * sizeof(double) * (double)n;
    double aggregate = 0.0, concurrent = 0.0;
    for (int k = 0; k < procs; k++) {
        double best = 1e300, sum = 0.0;
        for (int r = 0; r < reps; r++) {
            if (sh->t[k][r] < best)
                best = sh->t[k][r];
            sum += sh->t[k][r];
        }
        printf("proc %d best_GBps %.3f mean_GBps %.3f best_s %.6f checksum_ok %d\n", k, bytes / best * 1e-9,
               bytes / (sum / reps) * 1e-9, best, sh->checksum[k] == 7.0 * (double)((n + 4095) / 4096));
        aggregate += bytes / best * 1e-9;
    }
    for (int r = 0; r < reps; r++) {
        double slowest = 0.0;
        for (int k = 0; k < procs; k++)
            if (sh->t[k][r] > slowest)
                slowest = sh->t[k][r];
        double rate = procs * bytes / slowest * 1e-9;
        if (rate > concurrent)
            concurrent = rate;
    }
    printf("aggregate_GBps %.3f\nconcurrent_GBps %.3f\n", aggregate, concurrent);
    pthread_barrier_destroy(&sh->barrier);
    munmap(sh, sizeof *sh);
    return 0;
}
