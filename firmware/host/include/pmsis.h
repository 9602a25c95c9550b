/*
 * The subset of GreenWaves' PMSIS API (and the FreeRTOS calls it brings) that tauhil's
 * GAP8 code uses, for this machine.  firmware/host/pmsis_stub.c implements the cluster
 * part, so that the host build runs firmware/gap8/cluster.c itself: pi_cl_team_fork is a
 * loop over core ids, L1 is a 64 KB arena whose over-budget allocation fails as on the
 * deck, and DMA is memcpy.  The rest is declared so that a test can compile
 * the sources of firmware/gap8/ against it (tests/test_firmware_gap8.py); the host never calls it.
 * Addresses that PMSIS passes as uint32_t are uintptr_t here, which is uint32_t on GAP8.
 */
#ifndef TAUHIL_HOST_PMSIS_H
#define TAUHIL_HOST_PMSIS_H

#include <stddef.h>
#include <stdint.h>

#define TAUHIL_HOST_L1_BYTES (64 * 1024)

struct pi_device {
    void *config, *data;
};

/* -- cluster, its clock, team, L1, DMA (implemented) -- */
struct pi_cluster_conf {
    int id;
};
struct pi_cluster_task {
    void (*entry)(void *);
    void *arg;
    void *stacks;
    uint32_t stack_size, slave_stack_size;
    int nb_cores;
};
typedef enum { PI_FREQ_DOMAIN_FC = 0, PI_FREQ_DOMAIN_CL = 1 } pi_freq_domain_e;
typedef enum { PI_CL_DMA_DIR_LOC2EXT = 0, PI_CL_DMA_DIR_EXT2LOC = 1 } pi_cl_dma_dir_e;
typedef struct {
    int id;
} pi_cl_dma_cmd_t;

void pi_cluster_conf_init(struct pi_cluster_conf *conf);
void pi_open_from_conf(struct pi_device *device, void *conf);
int pi_cluster_open(struct pi_device *device);
void pi_cluster_close(struct pi_device *device);
int pi_freq_set(pi_freq_domain_e domain, uint32_t frequency_hz);
struct pi_cluster_task *pi_cluster_task(struct pi_cluster_task *task, void (*entry)(void *), void *arg);
int pi_cluster_send_task_to_cl(struct pi_device *device, struct pi_cluster_task *task);
void pi_cl_team_fork(int nb_cores, void (*entry)(void *), void *arg);
int pi_core_id(void);
int pi_cl_cluster_nb_cores(void);
void *pi_cl_l1_malloc(struct pi_device *device, uint32_t size);
void pi_cl_l1_free(struct pi_device *device, void *chunk, uint32_t size);
void pi_cl_dma_cmd(uintptr_t ext, uintptr_t loc, uint32_t size, pi_cl_dma_dir_e dir, pi_cl_dma_cmd_t *cmd);
void pi_cl_dma_cmd_wait(pi_cl_dma_cmd_t *cmd);

/* -- the fabric controller and FreeRTOS (declared only) -- */
typedef long BaseType_t;
typedef unsigned long TickType_t;
typedef void *TaskHandle_t;
#define pdPASS (1)
#define tskIDLE_PRIORITY (0)
#define configMINIMAL_STACK_SIZE (256)
#define portMAX_DELAY ((TickType_t)~0ul)

int pmsis_kickoff(void *entry);
void pmsis_exit(int status);
unsigned long long pi_time_get_us(void);
void *pmsis_l2_malloc(uint32_t size);
void pmsis_l2_malloc_free(void *chunk, uint32_t size);
BaseType_t xTaskCreate(void (*code)(void *), const char *name, uint32_t stack_words, void *parameters,
                       unsigned long priority, TaskHandle_t *created);
void vTaskDelay(TickType_t ticks);
TickType_t xTaskGetTickCount(void);

#endif /* TAUHIL_HOST_PMSIS_H */
