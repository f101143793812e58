/** The few Plotly entry points ArthroPlan uses (plotly.js-dist-min ships no type declarations). */
declare module "plotly.js-dist-min" {
  export type Data = Record<string, unknown>;
  export type Layout = Record<string, unknown>;
  export type Config = Record<string, unknown>;
  export interface PlotlyStatic {
    newPlot(element: HTMLElement, data: Data[], layout?: Layout, config?: Config): Promise<HTMLElement>;
    react(element: HTMLElement, data: Data[], layout?: Layout, config?: Config): Promise<HTMLElement>;
    restyle(
      element: HTMLElement,
      update: Record<string, unknown>,
      traces?: number | number[],
    ): Promise<HTMLElement>;
    relayout(element: HTMLElement, update: Record<string, unknown>): Promise<HTMLElement>;
    purge(element: HTMLElement): void;
    Plots: { resize(element: HTMLElement): void };
  }
  const Plotly: PlotlyStatic;
  export default Plotly;
}
