/** The home page: a New scene form with live job progress, and the list of scenes. */
import { api, followJob, ServerError, type SceneSummary } from './api';

const PRESETS: Record<string, number> = { draft: 512, standard: 2048, high: 4096 };

export function mountHome(root: HTMLElement): void {
  root.innerHTML = `
    <section id="new-scene">
      <h2>New scene</h2>
      <form id="create">
        <label for="prompt">Describe a place</label>
        <input id="prompt" name="prompt" type="text" maxlength="2000" placeholder="a cozy living room with a sofa and a lamp" />
        <label for="seed">Seed</label> <input id="seed" name="seed" type="number" min="0" max="4294967295" value="0" />
        <label for="quality">Quality</label>
        <select id="quality" name="quality">
          <option value="draft">draft (512 px)</option>
          <option value="standard" selected>standard (2048 px)</option>
          <option value="high">high (4096 px)</option>
        </select>
        <button type="submit">Create</button>
      </form>
      <div id="job" hidden>
        <p id="job-stage"></p>
        <progress id="job-progress" max="1" value="0"></progress>
        <button id="job-cancel" type="button">Cancel</button>
      </div>
      <p id="create-error" role="alert" hidden></p>
    </section>
    <section>
      <h2>Scenes</h2>
      <ul id="scenes" class="scenes"></ul>
    </section>`;
  const form = root.querySelector<HTMLFormElement>('#create')!;
  form.addEventListener('submit', (event) => {
    event.preventDefault();
    void create(root, form);
  });
  void refresh(root);
}

async function create(root: HTMLElement, form: HTMLFormElement): Promise<void> {
  const errorBox = root.querySelector<HTMLElement>('#create-error')!;
  const panel = root.querySelector<HTMLElement>('#job')!;
  const stage = root.querySelector<HTMLElement>('#job-stage')!;
  const bar = root.querySelector<HTMLProgressElement>('#job-progress')!;
  errorBox.hidden = true;
  const data = new FormData(form);
  try {
    const { job_id, scene_id } = await api.createScene(String(data.get('prompt') ?? ''), Number(data.get('seed') ?? 0), PRESETS[String(data.get('quality'))]);
    panel.hidden = false;
    const started = performance.now();
    root.querySelector<HTMLButtonElement>('#job-cancel')!.onclick = () => void api.cancel(job_id).catch(() => undefined);
    const job = await followJob(job_id, (update) => {
      const seconds = ((performance.now() - started) / 1000).toFixed(0);
      stage.textContent = `${update.status}${update.stage ? ` · ${update.stage}` : ''} · ${seconds} s`;
      bar.value = update.progress;
    });
    panel.hidden = true;
    if (job.status === 'done') {
      location.assign(`/scenes/${scene_id}`);
      return;
    }
    showError(errorBox, job.status === 'cancelled' ? 'Cancelled.' : `The scene could not be made: ${job.error ?? 'unknown error'}`);
    void refresh(root);
  } catch (err) {
    panel.hidden = true;
    if (err instanceof ServerError) {
      const what = err.field ? ` (${err.field})` : '';
      showError(errorBox, err.status === 503 ? 'The server is busy with other scenes; try again in a minute.' : `${err.message}${what}`);
    } else showError(errorBox, `The server could not be reached: ${(err as Error).message}`);
  }
}

function showError(box: HTMLElement, text: string): void {
  box.textContent = text;
  box.hidden = false;
}

async function refresh(root: HTMLElement): Promise<void> {
  const list = root.querySelector<HTMLUListElement>('#scenes')!;
  try {
    const { scenes } = await api.scenes();
    list.replaceChildren(...scenes.map(sceneCard));
    if (scenes.length === 0) list.replaceChildren(Object.assign(document.createElement('li'), { textContent: 'No scenes yet.' }));
  } catch (err) {
    list.replaceChildren(Object.assign(document.createElement('li'), { textContent: `Scenes unavailable: ${(err as Error).message}` }));
  }
}

function sceneCard(scene: SceneSummary): HTMLLIElement {
  const li = document.createElement('li');
  const link = Object.assign(document.createElement('a'), { href: `/scenes/${scene.scene_id}` });
  if (scene.panorama) link.append(Object.assign(document.createElement('img'), { src: scene.panorama, alt: scene.prompt, loading: 'lazy' }));
  const caption = document.createElement('span');
  const date = new Date(scene.created_at * 1000).toLocaleString();
  caption.textContent = `${scene.prompt || '(no prompt)'} · ${scene.status} · rev ${scene.revision} · ${date}`;
  link.append(caption);
  li.append(link);
  li.dataset.status = scene.status;
  return li;
}
