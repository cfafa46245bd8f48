// The page's side of the worker: each request a promise, progress reported on the way.
// A worker whose engine panicked is replaced, so the next file still works.

import type { Request, Reply } from './protocol';

export interface Progress {
  phase: 'reading' | 'analysing';
  done: number;
  total: number;
}

export interface EngineInfo {
  version: string;
  models: [string, string][];
}

interface Pending {
  resolve: (value: unknown) => void;
  reject: (error: Error) => void;
  progress?: (p: Progress) => void;
}

export class Engine {
  private worker!: Worker;
  private next = 1;
  private pending = new Map<number, Pending>();
  readonly info: Promise<EngineInfo>;
  private resolveInfo!: (info: EngineInfo) => void;

  constructor() {
    this.info = new Promise((resolve) => (this.resolveInfo = resolve));
    this.start();
  }

  private start(): void {
    this.worker = new Worker(new URL('./worker.ts', import.meta.url), { type: 'module' });
    this.worker.onmessage = (event: MessageEvent<Reply>) => this.receive(event.data);
    this.worker.onerror = (event) => {
      for (const p of this.pending.values()) p.reject(new Error(`the engine failed to start: ${event.message}`));
      this.pending.clear();
    };
  }

  private receive(reply: Reply): void {
    if (reply.id === 0 && reply.kind === 'ok') {
      this.resolveInfo(reply.value as EngineInfo);
      return;
    }
    const pending = this.pending.get(reply.id);
    if (!pending) return;
    if (reply.kind === 'progress') {
      pending.progress?.(reply);
      return;
    }
    this.pending.delete(reply.id);
    if (reply.kind === 'ok') {
      pending.resolve(reply.value);
    } else {
      if (reply.fatal) this.restart();
      pending.reject(new Error(reply.message));
    }
  }

  private restart(): void {
    this.worker.terminate();
    for (const p of this.pending.values()) p.reject(new Error('the engine was restarted'));
    this.pending.clear();
    this.start();
  }

  request<T>(request: Request, progress?: (p: Progress) => void): Promise<T> {
    const id = this.next++;
    return new Promise<T>((resolve, reject) => {
      this.pending.set(id, { resolve: resolve as (value: unknown) => void, reject, progress });
      this.worker.postMessage({ id, request });
    });
  }
}
